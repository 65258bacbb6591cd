// Background level and noise of an 8-bit image from its histogram (private to reconstruct).
#pragma once

#include <opencv2/core.hpp>

namespace aosat::reconstruct::detail {

// Median, and the standard deviation of the pixels within 3 sigma of it (iterated from
// 1.4826 MAD, corrected for the truncation: a Gaussian cut at +-3 sigma keeps 0.9733 of its
// variance). The clipped standard deviation, unlike the integer MAD, resolves noise of 1-3 DN.
// O(pixels); robust while grains or lines cover less than half of the image.
void background_noise(const cv::Mat& img_u8, double& background, double& sigma);

}  // namespace aosat::reconstruct::detail
