#pragma once
// OpenCV 4.6's headers mix enumeration types in arithmetic, which C++20 deprecates; the warnings
// are theirs, not ours. Private to src/recon: no public header exposes OpenCV.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wdeprecated-enum-enum-conversion"
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#pragma GCC diagnostic pop
