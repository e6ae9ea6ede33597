// SPDX-License-Identifier: MIT OR Apache-2.0
//
// OpenCV's IPPE_SQUARE timed from C++, without Python's call overhead: the peer of
// `benches/pose_vs_opencv.py`'s speed table, on the same corners. Reads a marker side (m), the
// camera matrix's fx, fy, cx, cy and then quads, eight numbers each (corners A, B, C, D as x y),
// whitespace-separated on stdin; prints one JSON line per call kind, microseconds per call, the
// best of three passes over all quads, one thread.
//
//   g++ -O2 -o ippe_square benches/ippe_square.cpp -I/usr/include/opencv4 -lopencv_calib3d -lopencv_core
//
// (Debian: `apt-get install libopencv-calib3d-dev g++`; `benches/pose_vs_opencv.py` builds and
// runs it where g++ and /usr/include/opencv4 are there.)

#include <chrono>
#include <cstdio>
#include <iostream>
#include <limits>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace {

template <typename F>
double best_us_per_call(std::size_t calls, F &&run_all) {
    double best = std::numeric_limits<double>::infinity();
    for (int pass = 0; pass < 3; ++pass) {
        const auto start = std::chrono::steady_clock::now();
        run_all();
        const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start;
        best = std::min(best, elapsed.count());
    }
    return best / static_cast<double>(calls) * 1e6;
}

}  // namespace

int main() {
    double side = 0.0, fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
    if (!(std::cin >> side >> fx >> fy >> cx >> cy) || !(side > 0.0)) {
        std::fprintf(stderr, "ippe_square: expected the side and fx fy cx cy first on stdin\n");
        return 2;
    }
    std::vector<std::vector<cv::Point2d>> quads;
    for (;;) {
        std::vector<cv::Point2d> quad(4);
        bool complete = true;
        for (auto &corner : quad) {
            complete = complete && static_cast<bool>(std::cin >> corner.x >> corner.y);
        }
        if (!complete) {
            break;
        }
        quads.push_back(std::move(quad));
    }
    if (quads.empty()) {
        std::fprintf(stderr, "ippe_square: no quads on stdin\n");
        return 2;
    }
    cv::setNumThreads(1);
    const double h = side / 2.0;
    // IPPE_SQUARE's required order: (-h, h), (h, h), (h, -h), (-h, -h), as visphere's A, B, C, D.
    const std::vector<cv::Point3d> object{{-h, h, 0.0}, {h, h, 0.0}, {h, -h, 0.0}, {-h, -h, 0.0}};
    const cv::Matx33d camera(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0);
    cv::Mat rvec, tvec;
    double checksum = 0.0;
    const double single = best_us_per_call(quads.size(), [&] {
        for (const auto &quad : quads) {
            cv::solvePnP(object, quad, camera, cv::noArray(), rvec, tvec, false,
                         cv::SOLVEPNP_IPPE_SQUARE);
            checksum += tvec.at<double>(2);
        }
    });
    std::vector<cv::Mat> rvecs, tvecs;
    const double both = best_us_per_call(quads.size(), [&] {
        for (const auto &quad : quads) {
            cv::solvePnPGeneric(object, quad, camera, cv::noArray(), rvecs, tvecs, false,
                                cv::SOLVEPNP_IPPE_SQUARE);
            checksum += tvecs.empty() ? 0.0 : tvecs[0].at<double>(2);
        }
    });
    std::printf("{\"bench\": \"cpp_solvepnp_ippe_square\", \"value\": %.6f, \"unit\": \"us\", \"count\": %zu, \"opencv\": \"%s\"}\n",
                single, quads.size(), CV_VERSION);
    std::printf("{\"bench\": \"cpp_solvepnpgeneric_ippe_square\", \"value\": %.6f, \"unit\": \"us\", \"count\": %zu, \"opencv\": \"%s\"}\n",
                both, quads.size(), CV_VERSION);
    // The sum keeps the calls from being optimised away; finite when every call solved.
    std::fprintf(stderr, "ippe_square: checksum %g\n", checksum);
    return 0;
}
