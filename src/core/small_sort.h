// core/small_sort.h — a stable sort for the short arrays of a frame (detections, people): an
// insertion sort, which allocates nothing (std::stable_sort takes a temporary buffer from the heap
// on every call, even for one element). Quadratic: for arrays of tens of elements.
#pragma once

#include <utility>

namespace mtc {

// Sorts [FIRST, LAST) by LESS, keeping the order of equal elements (the result of std::stable_sort).
template <class T, class Less>
void small_stable_sort(T* first, T* last, Less less) {
  for (T* i = first + (first != last); i < last; ++i) {
    T v = std::move(*i);
    T* j = i;
    for (; j > first && less(v, *(j - 1)); --j) *j = std::move(*(j - 1));
    *j = std::move(v);
  }
}

}  // namespace mtc
