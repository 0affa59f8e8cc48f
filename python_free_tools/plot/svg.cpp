// SVG rendering for plot/svg.hpp.
#include "plot/svg.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "miso/atomic_file.hpp"
#include "miso/error.hpp"

namespace miso::plot {

namespace {

const char* kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                          "#bcbd22", "#17becf", "#393b79", "#637939", "#843c39"};

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else o += c;
  }
  return o;
}

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

// "Nice" tick positions covering [lo, hi].
std::vector<double> ticks(double lo, double hi, int target = 6) {
  const double span = hi - lo > 0 ? hi - lo : 1.0;
  const double raw = span / target, mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (raw <= m * mag) { step = m * mag; break; }
  std::vector<double> t;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) t.push_back(std::fabs(v) < 1e-12 * span ? 0 : v);
  return t;
}

std::string csv_path(const std::string& svg) {
  const auto dot = svg.rfind(".svg");
  return (dot != std::string::npos && dot + 4 == svg.size() ? svg.substr(0, dot) : svg) + ".csv";
}

}  // namespace

std::string render_svg(const LineChart& c, int W, int Hh) {
  const double L = 70, R = 200, T = 40, B = 55;
  auto tx = [&](double v) { return c.log_x ? std::log10(std::max(v, 1e-300)) : v; };
  auto ty = [&](double v) { return c.log_y ? std::log10(std::max(v, 1e-300)) : v; };
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const auto& s : c.series)
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i])) continue;
      const double e = i < s.err.size() ? s.err[i] : 0;
      x0 = std::min(x0, tx(s.x[i])); x1 = std::max(x1, tx(s.x[i]));
      // On a log axis an error bar reaching zero or below would stretch the axis to 1e-300: clip it.
      const double lo = c.log_y && s.y[i] - e <= 0 ? s.y[i] : s.y[i] - e;
      y0 = std::min(y0, ty(lo)); y1 = std::max(y1, ty(s.y[i] + e));
    }
  if (x0 > x1) { x0 = 0; x1 = 1; y0 = 0; y1 = 1; }
  if (x1 - x0 < 1e-12) { x0 -= 0.5; x1 += 0.5; }
  if (y1 - y0 < 1e-12) { y0 -= 0.5; y1 += 0.5; }
  const double padx = 0.04 * (x1 - x0), pady = 0.06 * (y1 - y0);
  x0 -= padx; x1 += padx; y0 -= pady; y1 += pady;
  double pw = W - L - R, ph = Hh - T - B;
  if (c.equal_aspect) {  // same metres per pixel on both axes
    const double sx = (x1 - x0) / pw, sy = (y1 - y0) / ph, s = std::max(sx, sy);
    const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
    x0 = cx - 0.5 * s * pw; x1 = cx + 0.5 * s * pw; y0 = cy - 0.5 * s * ph; y1 = cy + 0.5 * s * ph;
  }
  auto px = [&](double v) { return L + (tx(v) - x0) / (x1 - x0) * pw; };
  auto py = [&](double v) { return T + ph - (ty(v) - y0) / (y1 - y0) * ph; };
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << Hh << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  o << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << W / 2 << "\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">" << esc(c.title) << "</text>\n";
  std::vector<double> xt = ticks(x0, x1);
  if (c.log_x) {  // log axes (K sweeps): tick the data's own x values, which are few and round
    std::vector<double> xs;
    for (const auto& s : c.series) xs.insert(xs.end(), s.x.begin(), s.x.end());
    std::sort(xs.begin(), xs.end());
    xs.erase(std::unique(xs.begin(), xs.end()), xs.end());
    if (!xs.empty() && xs.size() <= 16) {
      xt.clear();
      for (double v : xs) xt.push_back(tx(v));
    }
  }
  for (double t : xt) {
    const double X = L + (t - x0) / (x1 - x0) * pw;
    o << "<line x1=\"" << X << "\" y1=\"" << T << "\" x2=\"" << X << "\" y2=\"" << T + ph << "\" stroke=\"#eee\"/>";
    o << "<text x=\"" << X << "\" y=\"" << T + ph + 16 << "\" text-anchor=\"middle\">" << num(c.log_x ? std::pow(10, t) : t) << "</text>\n";
  }
  for (double t : ticks(y0, y1)) {
    const double Y = T + ph - (t - y0) / (y1 - y0) * ph;
    o << "<line x1=\"" << L << "\" y1=\"" << Y << "\" x2=\"" << L + pw << "\" y2=\"" << Y << "\" stroke=\"#eee\"/>";
    o << "<text x=\"" << L - 6 << "\" y=\"" << Y + 4 << "\" text-anchor=\"end\">" << num(c.log_y ? std::pow(10, t) : t) << "</text>\n";
  }
  o << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << pw << "\" height=\"" << ph << "\" fill=\"none\" stroke=\"#333\"/>\n";
  o << "<text x=\"" << L + pw / 2 << "\" y=\"" << Hh - 14 << "\" text-anchor=\"middle\">" << esc(c.xlabel) << "</text>\n";
  o << "<text transform=\"translate(18," << T + ph / 2 << ") rotate(-90)\" text-anchor=\"middle\">" << esc(c.ylabel) << "</text>\n";
  o << "<clipPath id=\"plot\"><rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << pw << "\" height=\"" << ph << "\"/></clipPath>\n<g clip-path=\"url(#plot)\">\n";
  for (size_t si = 0; si < c.series.size(); ++si) {
    const auto& s = c.series[si];
    const std::string col = s.color.empty() ? kPalette[si % 13] : s.color;
    o << "<polyline fill=\"none\" stroke=\"" << col << "\" stroke-width=\"2\"" << (s.dashed ? " stroke-dasharray=\"6 4\"" : "") << " points=\"";
    for (size_t i = 0; i < s.x.size(); ++i)
      if (std::isfinite(s.y[i])) o << px(s.x[i]) << "," << py(s.y[i]) << " ";
    o << "\"/>\n";
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i])) continue;
      if (i < s.err.size() && s.err[i] > 0)
        o << "<line x1=\"" << px(s.x[i]) << "\" y1=\"" << py(c.log_y && s.y[i] - s.err[i] <= 0 ? s.y[i] : s.y[i] - s.err[i]) << "\" x2=\"" << px(s.x[i]) << "\" y2=\""
          << py(s.y[i] + s.err[i]) << "\" stroke=\"" << col << "\"/>\n";
      if (s.markers) o << "<circle cx=\"" << px(s.x[i]) << "\" cy=\"" << py(s.y[i]) << "\" r=\"3\" fill=\"" << col << "\"/>\n";
    }
  }
  o << "</g>\n";
  int legend_row = 0;
  for (size_t si = 0; si < c.series.size(); ++si) {
    if (c.series[si].name.empty()) continue;  // unnamed series (e.g. many candidates) share one entry
    const std::string col = c.series[si].color.empty() ? kPalette[si % 13] : c.series[si].color;
    const double Y = T + 10 + 18.0 * legend_row++;
    o << "<line x1=\"" << L + pw + 12 << "\" y1=\"" << Y << "\" x2=\"" << L + pw + 34 << "\" y2=\"" << Y << "\" stroke=\"" << col
      << "\" stroke-width=\"2\"" << (c.series[si].dashed ? " stroke-dasharray=\"6 4\"" : "") << "/>";
    o << "<text x=\"" << L + pw + 40 << "\" y=\"" << Y + 4 << "\">" << esc(c.series[si].name) << "</text>\n";
  }
  o << "</svg>\n";
  return o.str();
}

std::string render_svg(const Heatmap& h, int W, int Hh) {
  const double L = 130, R = 30, T = 40, B = 55;
  const size_t rows = h.values.size(), cols = rows ? h.values[0].size() : 0;
  double vmax = 0;
  for (const auto& r : h.values) for (double v : r) vmax = std::max(vmax, v);
  if (vmax <= 0) vmax = 1;
  const double cw = (W - L - R) / std::max<size_t>(cols, 1), ch = (Hh - T - B) / std::max<size_t>(rows, 1);
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << Hh << "\" font-family=\"sans-serif\" font-size=\"11\">\n";
  o << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << W / 2 << "\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">" << esc(h.title) << " (max " << num(vmax) << ")</text>\n";
  for (size_t r = 0; r < rows; ++r) {
    for (size_t c = 0; c < cols; ++c) {
      const double v = h.values[r][c] / vmax;  // white -> dark blue
      const int red = static_cast<int>(255 - 225 * v), green = static_cast<int>(255 - 165 * v), blue = static_cast<int>(255 - 75 * v);
      o << "<rect x=\"" << L + c * cw << "\" y=\"" << T + r * ch << "\" width=\"" << cw << "\" height=\"" << ch
        << "\" fill=\"rgb(" << red << "," << green << "," << blue << ")\"><title>" << num(h.values[r][c]) << "</title></rect>\n";
    }
    if (r < h.row_labels.size())
      o << "<text x=\"" << L - 6 << "\" y=\"" << T + (r + 0.5) * ch + 4 << "\" text-anchor=\"end\">" << esc(h.row_labels[r]) << "</text>\n";
  }
  const size_t every = std::max<size_t>(1, cols / 16);
  for (size_t c = 0; c < cols && c < h.col_labels.size(); c += every)
    o << "<text x=\"" << L + (c + 0.5) * cw << "\" y=\"" << T + rows * ch + 14 << "\" text-anchor=\"middle\">" << esc(h.col_labels[c]) << "</text>\n";
  o << "<text x=\"" << L + (W - L - R) / 2 << "\" y=\"" << Hh - 12 << "\" text-anchor=\"middle\">" << esc(h.xlabel) << "</text>\n";
  o << "</svg>\n";
  return o.str();
}

void write_chart(const std::string& path, const LineChart& c) {
  write_file_atomic(path, render_svg(c));
  std::ostringstream csv;
  csv << "series,x,y,err\n";
  for (const auto& s : c.series)
    for (size_t i = 0; i < s.x.size(); ++i)
      csv << '"' << s.name << "\"," << s.x[i] << "," << s.y[i] << "," << (i < s.err.size() ? s.err[i] : 0.0) << "\n";
  write_file_atomic(csv_path(path), csv.str());
}

void write_heatmap(const std::string& path, const Heatmap& h) {
  write_file_atomic(path, render_svg(h));
  std::ostringstream csv;
  csv << "row";
  for (const auto& c : h.col_labels) csv << "," << c;
  csv << "\n";
  for (size_t r = 0; r < h.values.size(); ++r) {
    csv << '"' << (r < h.row_labels.size() ? h.row_labels[r] : "") << '"';
    for (double v : h.values[r]) csv << "," << v;
    csv << "\n";
  }
  write_file_atomic(csv_path(path), csv.str());
}

}  // namespace miso::plot
