// The trainer's engine on the GPU (host/nn/train_engine.hpp): the dataset's features and oracle
// trajectories are uploaded once; a step gathers its rows on the device, runs DeviceTransformer's
// forward (the CPU's dropout masks), the task's device loss, backward, the ranks' gradient sum (through
// host memory, as the CPU engine's), clipping and AdamW, and brings back four doubles (the loss terms).
// Parameters and AdamW moments stay on the device until sync_to_host(). Same seed, same GPU: same bits
// (cuBLAS on one stream, fixed-order reductions). Tested against the CPU engine in tests/cuda/train_test.cpp.
#include <cuda_runtime.h>

#include <algorithm>
#include <memory>

#include "cuda/common/buffer.h"
#include "cuda/common/check.h"
#include "cuda/device_info.h"
#include "cuda/nn/loss.h"
#include "cuda/nn/train_device.h"
#include "cuda/nn/train_layers.h"
#include "cuda/nn/transformer_train.h"
#include "host/nn/train_engine.hpp"
#include "miso/error.hpp"

namespace miso::cuda::train {

namespace {

// Rows idx[0, n) of three per-instance arrays (row sizes fs, us, xs) into contiguous batch arrays.
__global__ void gather_rows_kernel(const int64_t* idx, int n, const float* feats, int fs, const float* u, int us,
                                   const float* x, int xs, float* bf, float* bu, float* bx) {
  for (int i = blockIdx.y; i < n; i += gridDim.y) {  // gridDim.y is capped at 65535: batches may be larger
    const int64_t j = idx[i];
    for (int e = blockIdx.x * blockDim.x + threadIdx.x; e < fs + us + xs; e += gridDim.x * blockDim.x) {
      if (e < fs) bf[static_cast<int64_t>(i) * fs + e] = feats[j * fs + e];
      else if (e < fs + us) bu[static_cast<int64_t>(i) * us + (e - fs)] = u[j * us + (e - fs)];
      else bx[static_cast<int64_t>(i) * xs + (e - fs - us)] = x[j * xs + (e - fs - us)];
    }
  }
}

class CudaTrainEngine final : public nn::TrainEngine {
 public:
  explicit CudaTrainEngine(const nn::TrainEngineInputs& in)
      : in_(in), c_(in.options.config), loss_(loss_kernels(in.options.task)), net_(c_, stream_.get()), P_(nn::param_count(c_)),
        M_(static_cast<int>(in.model.members.size())) {
    const io::Dataset& d = in.data;
    const nn::TrainOptions& o = in.options;
    MISO_CHECK(c_.src_len == d.H, "train --backend cuda: the network's src_len ", c_.src_len, " != the dataset's horizon ", d.H);
    fs_ = c_.src_len * c_.src_dim;
    us_ = d.H * d.nu;
    xs_ = (d.H + 1) * d.nx;
    MISO_CHECK(in.feats.size() == static_cast<size_t>(d.n) * fs_, "train --backend cuda: features of ", in.feats.size(),
               " values for ", d.n, " instances of ", fs_);
    feats_.resize(in.feats.size());
    feats_.upload(in.feats.data(), in.feats.size(), stream_.get());
    us_all_.resize(d.input_trajectory.size());
    us_all_.upload(d.input_trajectory.data(), d.input_trajectory.size(), stream_.get());
    xs_all_.resize(d.state_trajectory.size());
    xs_all_.upload(d.state_trajectory.data(), d.state_trajectory.size(), stream_.get());

    const nn::Scaler& su = in.model.scalers.input_trajectory;
    if (!su.mean.empty()) {
      u_mean_.resize(su.mean.size());
      u_mean_.upload(su.mean.data(), su.mean.size(), stream_.get());
      u_scale_.resize(su.scale.size());
      u_scale_.upload(su.scale.data(), su.scale.size(), stream_.get());
    }
    params_.resize(static_cast<size_t>(M_) * P_);
    m_.resize(params_.size());
    v_.resize(params_.size());
    for (int k = 0; k < M_; ++k) {
      MISO_CHECK(static_cast<int64_t>(in.model.members[k].size()) == P_, "train --backend cuda: member ", k, " has ",
                 in.model.members[k].size(), " parameters, the configuration ", P_);
      MISO_CUDA_CHECK(cudaMemcpyAsync(params_.data() + k * P_, in.model.members[k].data(), sizeof(float) * P_,
                                      cudaMemcpyHostToDevice, stream_.get()));
      MISO_CUDA_CHECK(cudaMemcpyAsync(m_.data() + k * P_, in.adam[k].m.data(), sizeof(float) * P_, cudaMemcpyHostToDevice, stream_.get()));
      MISO_CUDA_CHECK(cudaMemcpyAsync(v_.data() + k * P_, in.adam[k].v.data(), sizeof(float) * P_, cudaMemcpyHostToDevice, stream_.get()));
    }
    std::vector<uint8_t> trainable(static_cast<size_t>(P_), 0);
    for (const nn::ParamSpec& p : nn::param_layout(c_))
      if (p.trainable) std::fill(trainable.begin() + p.offset, trainable.begin() + p.offset + p.size, uint8_t{1});
    trainable_.resize(trainable.size());
    trainable_.upload(trainable.data(), trainable.size(), stream_.get());
    grads_.resize(static_cast<size_t>(P_));
    clip_work_.resize(static_cast<size_t>(clip_work_doubles(P_)));
    norm_.resize(1);
    terms_.resize(4);
    stream_.sync();  // the host vectors above may go away after the constructor
  }

  nn::LossTerms train_step(int m, const std::vector<int64_t>& order, size_t begin, size_t end, size_t lo, size_t hi,
                           const nn::DropoutRng& drop) override {
    const nn::TrainOptions& o = in_.options;
    const nn::DataParallel& dp = o.data_parallel;
    const int n = static_cast<int>(hi - lo), K = c_.K;
    float* params = params_.data() + static_cast<size_t>(m) * P_;
    cudaStream_t s = stream_.get();
    nn::LossTerms r;
    if (n > 0) {
      gather(order.data() + lo, n);
      y_.reserve(static_cast<size_t>(n) * c_.src_len * K * c_.out_dim);
      dy_.reserve(y_.size());
      net_.forward(params, b_src_.data(), n, y_.data(), &drop);
      const float share = dp.size > 1 ? static_cast<float>(static_cast<double>(n) / static_cast<double>(end - begin)) : 1.f;
      loss_(o.loss, o.weights, y_.data(), u_mean_.size() ? u_mean_.data() : nullptr,
                u_scale_.size() ? u_scale_.data() : nullptr, b_us_.data(), b_xs_.data(), n, K, dy_.data(), share, terms_.data(),
                loss_ws_, s);
      net_.backward(params, dy_.data(), grads_.data(), nn::GradientMode::Overwrite);
      r = download_terms();
    } else {
      MISO_CUDA_CHECK(cudaMemsetAsync(grads_.data(), 0, sizeof(float) * P_, s));
    }
    if (dp.sum_gradients) {  // the ranks' sum goes through host memory, as the CPU engine's
      host_grads_.resize(static_cast<size_t>(P_));
      grads_.download(host_grads_.data(), P_, s);
      stream_.sync();
      dp.sum_gradients(host_grads_.data(), P_);
      grads_.upload(host_grads_.data(), P_, s);
    }
    clip_grad_norm(grads_.data(), P_, o.clip, norm_.data(), clip_work_.data(), s);
    const AdamWParams ap{o.lr, 0.9, 0.999, 1e-8, o.weight_decay};
    in_.adam[m].step += 1;
    adamw_step(ap, in_.adam[m].step, params, m_.data() + static_cast<size_t>(m) * P_, v_.data() + static_cast<size_t>(m) * P_,
               grads_.data(), trainable_.data(), P_, s);
    return r;
  }

  nn::LossTerms validate(const std::vector<int64_t>& idx) override {
    const nn::TrainOptions& o = in_.options;
    const int KM = c_.K * M_, row = c_.K * c_.out_dim, T = c_.src_len;
    cudaStream_t s = stream_.get();
    nn::LossTerms sum;
    for (size_t begin = 0; begin < idx.size(); begin += static_cast<size_t>(o.batch)) {
      const int n = static_cast<int>(std::min(idx.size(), begin + static_cast<size_t>(o.batch)) - begin);
      gather(idx.data() + begin, n);
      y_all_.reserve(static_cast<size_t>(n) * T * KM * c_.out_dim);
      for (int k = 0; k < M_; ++k) {
        const float* params = params_.data() + static_cast<size_t>(k) * P_;
        if (M_ == 1) {
          net_.forward(params, b_src_.data(), n, y_all_.data(), nullptr);
          continue;
        }
        // An ensemble's member k fills candidate slots [k K, (k+1) K) of every (b, t) row.
        y_.reserve(static_cast<size_t>(n) * T * row);
        net_.forward(params, b_src_.data(), n, y_.data(), nullptr);
        MISO_CUDA_CHECK(cudaMemcpy2DAsync(y_all_.data() + static_cast<size_t>(k) * row, sizeof(float) * KM * c_.out_dim, y_.data(),
                                          sizeof(float) * row, sizeof(float) * row, static_cast<size_t>(n) * T,
                                          cudaMemcpyDeviceToDevice, s));
      }
      loss_(o.loss, o.weights, y_all_.data(), u_mean_.size() ? u_mean_.data() : nullptr,
                u_scale_.size() ? u_scale_.data() : nullptr, b_us_.data(), b_xs_.data(), n, KM, nullptr, 1.f, terms_.data(), loss_ws_, s);
      const nn::LossTerms r = download_terms();
      sum.add_scaled(r, n);
    }
    const double N = static_cast<double>(idx.size());
    if (N > 0) sum.divide(N);
    return sum;
  }

  void sync_to_host() override {
    cudaStream_t s = stream_.get();
    for (int k = 0; k < M_; ++k) {
      MISO_CUDA_CHECK(cudaMemcpyAsync(in_.model.members[k].data(), params_.data() + k * P_, sizeof(float) * P_, cudaMemcpyDeviceToHost, s));
      MISO_CUDA_CHECK(cudaMemcpyAsync(in_.adam[k].m.data(), m_.data() + k * P_, sizeof(float) * P_, cudaMemcpyDeviceToHost, s));
      MISO_CUDA_CHECK(cudaMemcpyAsync(in_.adam[k].v.data(), v_.data() + k * P_, sizeof(float) * P_, cudaMemcpyDeviceToHost, s));
    }
    stream_.sync();
  }
  const char* name() const override { return "cuda"; }

 private:
  void gather(const int64_t* rows, int n) {
    cudaStream_t s = stream_.get();
    idx_.reserve(static_cast<size_t>(n));
    idx_.upload(rows, static_cast<size_t>(n), s);
    b_src_.reserve(static_cast<size_t>(n) * fs_);
    b_us_.reserve(static_cast<size_t>(n) * us_);
    b_xs_.reserve(static_cast<size_t>(n) * xs_);
    const int per = fs_ + us_ + xs_;
    const dim3 grid(static_cast<unsigned>(std::min(8, (per + 255) / 256)), static_cast<unsigned>(std::min(n, 65535)));
    gather_rows_kernel<<<grid, 256, 0, s>>>(idx_.data(), n, feats_.data(), fs_, us_all_.data(), us_, xs_all_.data(), xs_,
                                            b_src_.data(), b_us_.data(), b_xs_.data());
    MISO_CUDA_CHECK_LAUNCH("gather_rows_kernel");
  }
  nn::LossTerms download_terms() {
    double t[4];
    terms_.download(t, 4, stream_.get());
    stream_.sync();
    nn::LossTerms r;
    r.total = t[0]; r.ctrl = t[1]; r.state = t[2]; r.pd = t[3];
    return r;
  }

  nn::TrainEngineInputs in_;
  nn::TransformerConfig c_;
  LaunchLossFn loss_;  //!< the task's device loss, looked up once
  Stream stream_;
  DeviceTransformer<float> net_;
  int64_t P_;
  int M_;
  int fs_ = 0, us_ = 0, xs_ = 0;
  DeviceBuffer<float> feats_, us_all_, xs_all_, params_, m_, v_, grads_;
  DeviceBuffer<double> u_mean_, u_scale_, clip_work_, norm_, terms_;
  DeviceBuffer<uint8_t> trainable_;
  DeviceBuffer<int64_t> idx_;
  DeviceBuffer<float> b_src_, b_us_, b_xs_, y_, dy_, y_all_;
  LossWorkspace loss_ws_;
  std::vector<float> host_grads_;
};

}  // namespace

void register_train_engine() {
  nn::set_cuda_train_engine([](const nn::TrainEngineInputs& in) -> std::unique_ptr<nn::TrainEngine> {
    MISO_CHECK(visible_device_count() > 0, "train --backend cuda: no CUDA device is visible");
    return std::make_unique<CudaTrainEngine>(in);
  });
}

}  // namespace miso::cuda::train
