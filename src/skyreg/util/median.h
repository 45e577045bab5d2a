// skyreg/util/median.h: the one home of the median (issue 23 section 4: there were six copies
// with three conventions). Two names, each with its convention for an even count:
//  - Median: numpy.median's convention, the mean of the two middle values; for every reported
//    statistic (timings, errors, summaries), so a figure can be checked against numpy.
//  - UpperMedian: the upper of the two middle values (element n / 2 of the sorted data), always
//    an element of the data; for the pipeline's robust estimators (background, noise, residual
//    scales), where ties at the median are counted (detect/background.cc) and where O(n)
//    selection in place matters. Its result is what those estimators always used.
#pragma once

#include <algorithm>
#include <cstddef>
#include <limits>
#include <vector>

namespace skyreg {

// The median of `values` (numpy.median's convention: the middle value of an odd count, the mean
// of the two middle values of an even count), reordering `values` in place; `if_empty` for no
// values. NaNs are not filtered (callers pass finite values).
template <typename T>
double MedianInPlace(std::vector<T>& values,
                     double if_empty = std::numeric_limits<double>::quiet_NaN()) {
  if (values.empty()) return if_empty;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  const double upper = static_cast<double>(*mid);
  if (values.size() % 2 == 1) return upper;
  // The lower middle value is the largest of the values before `mid`.
  return 0.5 * (upper + static_cast<double>(*std::max_element(values.begin(), mid)));
}

// The same median of a copy of `values`.
inline double Median(std::vector<double> values,
                     double if_empty = std::numeric_limits<double>::quiet_NaN()) {
  return MedianInPlace(values, if_empty);
}

// The upper median: element n / 2 of `values` once sorted (for an even count the upper of the
// two middle values), found by selection, reordering `values` in place. Requires a non-empty
// vector.
template <typename T>
T UpperMedianInPlace(std::vector<T>& values) {
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

}  // namespace skyreg
