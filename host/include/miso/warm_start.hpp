// Warm starts (spec/reference.md §2.3): the previous solution shifted one step and zero-padded;
// driving re-simulates the shifted inputs from the current state (inputs clipped), the others keep
// the shifted states as they are. Also: adding the warm start as one more candidate (MISO*).
#pragma once

#include <string>
#include <vector>

namespace miso {

/**
 * @brief The warm start for the next step from the previous solution.
 * @param prev_controls (H, NU) previous solution; prev_states (H+1, NX) its states.
 * @param x0 (NX) the current state (used by tasks that re-simulate).
 * @param ws_controls (H, NU) out; ws_states (H+1, NX) out.
 */
template <class S>
void shift_warm_start(const std::string& task, const S* prev_controls, const S* prev_states, const S* x0,
                      S* ws_controls, S* ws_states);

//! The first step of an episode: zero controls and zero states (the reference's convention).
template <class S>
void zero_warm_start(const std::string& task, S* ws_controls /*(H,NU)*/, S* ws_states /*(H+1,NX)*/);

//! MISO*: (B,K,H,NU) candidates and (B,H,NU) warm starts -> (B,K+1,H,NU) with the warm start as
//! candidate 0 (so it keeps the RNG stream a warm-start-only solve gives it) and the K after it.
template <class S>
std::vector<S> with_warm_start_candidate(const std::vector<S>& candidates, int B, int K, const std::vector<S>& warm_start,
                                         int H, int nu);

}  // namespace miso
