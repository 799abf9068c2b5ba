// Tests of capture::IdRootSpeed, the root-speed check per person id that People::back applies to
// what it writes: an id handed to someone else far away is refused, a person walking is not, and
// the check looks only at the frame just before.
#include <doctest/doctest.h>

#include "capture/people.h"

using namespace mtc;
using namespace mtc::capture;

TEST_CASE("IdRootSpeed refuses an id whose pelvis moves faster than a person can") {
  IdRootSpeed g;
  const int ids[2] = {3, 7};
  const double at[2][3] = {{0.5, 0.2, 7.8}, {3.2, 0.4, 13.1}};
  // nothing committed yet: every id is plausible
  CHECK(g.plausible(10, 10.0, 3, at[1]));
  g.commit(10, ids, at, 2);
  // at 10 fps, 10 m/s is 1 m per frame
  const double walk[3] = {0.6, 0.2, 7.9};   // 0.14 m: a walk
  const double other[3] = {3.2, 0.4, 13.1};  // 5.9 m: person 7's place
  const double edge_in[3] = {0.5, 0.2, 8.75};  // 0.95 m
  const double edge_out[3] = {0.5, 0.2, 8.85};  // 1.05 m
  CHECK(g.plausible(11, 10.0, 3, walk));
  CHECK_FALSE(g.plausible(11, 10.0, 3, other));
  CHECK(g.plausible(11, 10.0, 3, edge_in));
  CHECK_FALSE(g.plausible(11, 10.0, 3, edge_out));
  CHECK(g.plausible(11, 10.0, 7, other));  // person 7 where person 7 was
  // at 30 fps the same step is three times as fast
  CHECK_FALSE(g.plausible(11, 30.0, 3, edge_in));
  // an id not written in the frame before, a frame that does not follow, no frame rate: no check
  CHECK(g.plausible(11, 10.0, 9, other));
  CHECK(g.plausible(12, 10.0, 3, other));
  CHECK(g.plausible(11, 0.0, 3, other));
  // the next commit replaces the last frame's people
  const int one[1] = {7};
  const double far[1][3] = {{9.0, 0.0, 20.0}};
  g.commit(11, one, far, 1);
  CHECK(g.plausible(12, 10.0, 3, other));
  CHECK_FALSE(g.plausible(12, 10.0, 7, at[1]));
}
