#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <random>
#include <wayfinder/core/error.h>
#include <wayfinder/vision/door_sign.h>

using namespace wayfinder;
using namespace wayfinder::vision;

namespace {

// A 20 x 10 cm plate with a dark outline and the number drawn with cv::putText, seen by a
// 640x480 camera (fx 535) at `distance_m`, turned by `yaw_deg` about the vertical axis,
// blurred and noisy, on a textured wall.
cv::Mat renderSign(const std::string& number, double distance_m, double yaw_deg, double x_offset_m,
                   uint32_t seed) {
  std::mt19937 rng(seed);
  cv::Mat plate(200, 400, CV_8UC3, cv::Scalar(235, 235, 235));
  cv::rectangle(plate, {0, 0}, {399, 199}, cv::Scalar(40, 40, 40), 10);
  int base = 0;
  const cv::Size ts = cv::getTextSize(number, cv::FONT_HERSHEY_SIMPLEX, 4.0, 10, &base);
  cv::putText(plate, number, {(400 - ts.width) / 2, (200 + ts.height) / 2},
              cv::FONT_HERSHEY_SIMPLEX, 4.0, cv::Scalar(20, 20, 20), 10, cv::LINE_AA);

  cv::Mat wall(480, 640, CV_8UC3);
  cv::randn(wall, cv::Scalar(150, 140, 130), cv::Scalar(12, 12, 12));
  cv::GaussianBlur(wall, wall, cv::Size(5, 5), 2.0);
  // Door frame edges beside the sign, as in a corridor.
  cv::rectangle(wall, {40, 0}, {70, 479}, cv::Scalar(90, 80, 70), cv::FILLED);

  const double fx = 535.4, fy = 539.2, cx = 320.1, cy = 247.6;
  const double yaw = yaw_deg * M_PI / 180.0;
  std::vector<cv::Point2f> src = {{0, 0}, {400, 0}, {400, 200}, {0, 200}};
  std::vector<cv::Point2f> dst;
  for (const auto& s : src) {
    const double X = (s.x / 400.0 - 0.5) * 0.20, Y = (s.y / 200.0 - 0.5) * 0.10;
    const double Xr = std::cos(yaw) * X + x_offset_m, Zr = -std::sin(yaw) * X + distance_m;
    dst.push_back(cv::Point2f(fx * Xr / Zr + cx, fy * (Y - 0.05) / Zr + cy));
  }
  const cv::Mat H = cv::getPerspectiveTransform(src, dst);
  cv::Mat warped, mask;
  cv::warpPerspective(plate, warped, H, wall.size(), cv::INTER_AREA);
  cv::warpPerspective(cv::Mat(plate.size(), CV_8U, cv::Scalar(255)), mask, H, wall.size());
  warped.copyTo(wall, mask);
  cv::GaussianBlur(wall, wall, cv::Size(0, 0), 0.5 + 0.5 * distance_m / 3.0);
  cv::Mat noise(wall.size(), CV_16SC3);
  cv::randn(noise, 0, 6);
  cv::Mat out;
  wall.convertTo(out, CV_16SC3);
  out += noise;
  out.convertTo(out, CV_8UC3);
  (void)rng;
  return out;
}

}  // namespace

TEST(DoorSign, ReadsACleanCrop) {
  DoorSignReader reader;
  cv::Mat crop(80, 200, CV_8UC1, cv::Scalar(240));
  cv::putText(crop, "412", {30, 60}, cv::FONT_HERSHEY_SIMPLEX, 2.0, cv::Scalar(10), 5);
  const DoorSignReading r = reader.readCrop(crop);
  EXPECT_EQ(r.text, "412");
  EXPECT_GE(r.votes, 2);  // passes on the cleaned binary and the grey crop agree
}

// A steep plate rectified too narrow (its depth across the plate under-estimated): the
// characters stand 2.5x closer than a number's spacing. DoorSignParams::char_pitch stretches
// the crop back before OCR.
TEST(DoorSign, ReadsACropRectifiedTooNarrow) {
  const std::vector<std::string> numbers = {"104", "111", "118", "123", "127", "130"};
  DoorSignParams on = DoorSignParams::oblique({numbers.begin(), numbers.end()});
  DoorSignParams off = on;
  off.char_pitch = 0;
  DoorSignReader with(on), without(off);
  int read_with = 0, read_without = 0;
  for (const auto& num : numbers) {
    cv::Mat plate(128, 256, CV_8UC1, cv::Scalar(238));
    int base = 0;
    const cv::Size ts = cv::getTextSize(num, cv::FONT_HERSHEY_DUPLEX, 2.6, 5, &base);
    cv::putText(plate, num, {(256 - ts.width) / 2, (128 + ts.height) / 2}, cv::FONT_HERSHEY_DUPLEX,
                2.6, cv::Scalar(15), 5, cv::LINE_AA);
    cv::Mat narrow;
    cv::resize(plate, narrow, cv::Size(256 / 10, 128 / 4), 0, 0, cv::INTER_AREA);  // 3.8 m
    read_with += with.readCrop(narrow).text == num;
    read_without += without.readCrop(narrow).text == num;
  }
  std::printf(
      "crops rectified 2.5x too narrow (32 px high): %d of %zu read with char_pitch, %d without\n",
      read_with, numbers.size(), read_without);
  EXPECT_GE(read_with, 5);
  EXPECT_GT(read_with, read_without);
}

// Per frame, and per pass: a sign passed is seen at 2, 1.5 and 1 m; it counts as read when
// one of those frames reads it right (the guide fuses readings over frames).
TEST(DoorSign, FindsAndReadsSignsFromOneToThreeMetres) {
  DoorSignReader reader;
  const std::vector<std::string> numbers = {"305", "412", "118", "207", "330", "129"};
  int frames2 = 0, read2 = 0, passes = 0, passes_read = 0, beyond = 0, read_beyond = 0, wrong = 0;
  uint32_t seed = 1;
  for (double yaw : {0.0, 25.0, 40.0}) {
    for (const auto& num : numbers) {
      const double side = seed % 3 == 0 ? -0.3 : seed % 3 == 1 ? 0.0 : 0.25;
      bool pass_ok = false;
      for (double d : {2.0, 1.5, 1.0, 2.5, 3.0}) {
        const cv::Mat img = renderSign(num, d, yaw, side * d, seed++);
        const auto reads = reader.read(img);
        const bool ok = !reads.empty() && reads[0].text == num;
        if (!reads.empty() && reads[0].text != num) ++wrong;
        if (d <= 2.0) {
          ++frames2;
          read2 += ok;
          pass_ok |= ok;
        } else {
          ++beyond;
          read_beyond += ok;
        }
        if (!ok)
          std::printf("door sign: %s at %.1f m, %.0f deg: %s\n", num.c_str(), d, yaw,
                      reads.empty() ? "nothing" : ("read " + reads[0].text).c_str());
      }
      ++passes;
      passes_read += pass_ok;
    }
  }
  std::printf(
      "door sign: frames within 2 m %d of %d (%.0f%%); passes within 2 m %d of %d "
      "(%.0f%%); frames at 2.5-3 m %d of %d; %d wrong readings in %d frames\n",
      read2, frames2, 100.0 * read2 / frames2, passes_read, passes, 100.0 * passes_read / passes,
      read_beyond, beyond, wrong, frames2 + beyond);
  // Measured 16 of 18 passes (89 %), 37 of 54 frames, 12 wrong readings with the default
  // (plate) reader; DoorSignParams::oblique: 17 of 18, 49 of 54, 8 wrong.
  EXPECT_GE(passes_read, passes * 8 / 10);
  EXPECT_GE(read2, frames2 * 6 / 10);
  EXPECT_LE(wrong, (frames2 + beyond) * 15 / 100);
}

TEST(DoorSign, NoSignNoReading) {
  DoorSignReader reader;
  cv::Mat wall(480, 640, CV_8UC3);
  cv::randn(wall, cv::Scalar(150, 140, 130), cv::Scalar(12, 12, 12));
  cv::GaussianBlur(wall, wall, cv::Size(5, 5), 2.0);
  EXPECT_TRUE(reader.read(wall).empty());
  DoorSignParams bad;
  bad.min_digits = 5;
  bad.max_digits = 3;
  EXPECT_THROW(DoorSignReader{bad}, InputError);
}

// A misread number must not become a landmark: unknown numbers are dropped, and a number
// is accepted only once two of the last five reading frames read it.
TEST(DoorSignVoter, AcceptsOnlyKnownNumbersReadInTwoRecentFrames) {
  auto reading = [](const std::string& text) {
    DoorSignReading r;
    r.text = text;
    r.box = cv::Rect(10, 10, 20, 10);
    return r;
  };
  DoorSignVoter voter({"101", "102", "117"});
  EXPECT_TRUE(voter.update({reading("117")}).empty());               // once: not yet
  EXPECT_TRUE(voter.update({reading("111"), reading("")}).empty());  // no such door
  const auto a = voter.update({reading("117"), reading("102")});
  ASSERT_EQ(a.size(), 1u);  // 117 twice within the window; 102 once
  EXPECT_EQ(a[0].text, "117");
  EXPECT_EQ(voter.update({reading("117")}).size(), 1u);  // stays accepted while seen
  EXPECT_EQ(voter.unknownRejected(), 1);
  EXPECT_EQ(voter.unconfirmedRejected(), 2);
  // Five frames without it: the window forgets it.
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(voter.update({}).empty());
  EXPECT_TRUE(voter.update({reading("117")}).empty());
  DoorSignVoteParams bad;
  bad.min_frames = 3;
  bad.window_frames = 2;
  EXPECT_THROW(DoorSignVoter({}, bad), InputError);
}

namespace {

// A 40 x 20 cm plate like the simulator's (light, dark 6/256 border, the number in Hershey
// duplex) on a wall beside a door whose steel frame it almost touches, seen by the camera at
// `range_m`, `bearing_deg` off the optical axis and `angle_deg` off the plate's normal: the
// view a walker gets of a sign beside a 2 m corridor.
cv::Mat renderCorridorSign(const std::string& number, double range_m, double bearing_deg,
                           double angle_deg, const PinholeCamera& cam, uint32_t seed) {
  cv::Mat tex(128, 256, CV_8UC3, cv::Scalar(238, 238, 238));
  cv::rectangle(tex, cv::Rect(0, 0, 256, 128), cv::Scalar(60, 60, 60), 6);
  int base = 0;
  double scale = 3.0;
  cv::Size ts = cv::getTextSize(number, cv::FONT_HERSHEY_DUPLEX, scale, 6, &base);
  while (ts.width > 220)
    ts = cv::getTextSize(number, cv::FONT_HERSHEY_DUPLEX, scale *= 0.85, 6, &base);
  cv::putText(tex, number, {(256 - ts.width) / 2, (128 + ts.height) / 2}, cv::FONT_HERSHEY_DUPLEX,
              scale, cv::Scalar(15, 15, 15), std::max(2, static_cast<int>(2 * scale)), cv::LINE_AA);
  cv::Mat img(cam.height, cam.width, CV_8UC3);
  cv::randn(img, cv::Scalar(165, 150, 170), cv::Scalar(10, 10, 10));
  cv::GaussianBlur(img, img, cv::Size(5, 5), 1.5);
  const double b = bearing_deg * M_PI / 180, a = angle_deg * M_PI / 180;
  const Eigen::Vector3d P = range_m * Eigen::Vector3d(std::sin(b), 0.0, std::cos(b));
  const Eigen::Vector3d to_cam = -P.normalized();
  const Eigen::Vector3d n = Eigen::AngleAxisd(-a, Eigen::Vector3d::UnitY()) * to_cam;
  const Eigen::Vector3d up(0, -1, 0), u = up.cross(n);
  auto px = [&](const Eigen::Vector3d& X) {
    const auto p = cam.project(X);
    return cv::Point2f(static_cast<float>(p->x()), static_cast<float>(p->y()));
  };
  auto quad = [&](double u0, double u1, double v0, double v1) {  // plate-relative metres
    return std::vector<cv::Point2f>{px(P + u0 * u + v1 * up), px(P + u1 * u + v1 * up),
                                    px(P + u1 * u + v0 * up), px(P + u0 * u + v0 * up)};
  };
  auto fill = [&](const std::vector<cv::Point2f>& q, const cv::Scalar& c) {
    std::vector<cv::Point> qi(q.begin(), q.end());
    cv::fillConvexPoly(img, qi, c, cv::LINE_AA);
  };
  fill(quad(-1.2, -0.28, -1.5, 0.45), cv::Scalar(60, 110, 160));   // door leaf
  fill(quad(-0.28, -0.22, -1.5, 0.5), cv::Scalar(185, 185, 190));  // steel frame
  const std::vector<cv::Point2f> plate = quad(-0.2, 0.2, -0.1, 0.1);
  const std::vector<cv::Point2f> src = {{0, 0}, {256, 0}, {256, 128}, {0, 128}};
  const cv::Mat H = cv::getPerspectiveTransform(src, plate);
  cv::Mat warped, mask;
  cv::warpPerspective(tex, warped, H, img.size(), cv::INTER_AREA);
  cv::warpPerspective(cv::Mat(tex.size(), CV_8U, cv::Scalar(255)), mask, H, img.size());
  warped.copyTo(img, mask);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.6);
  cv::Mat noise(img.size(), CV_16SC3), out;
  cv::theRNG().state = seed;
  cv::randn(noise, 0, 3);
  img.convertTo(out, CV_16SC3);
  out += noise;
  out.convertTo(out, CV_8UC3);
  return out;
}

}  // namespace

// The corridor views: 55-75 deg off the plate's normal at 1.6-2.6 m, the plate beside a door
// frame (no clear outline on that side), read with the camera's intrinsics (rectified to the
// true aspect) among the building's numbers.
TEST(DoorSign, ReadsObliqueSignsBesideADoorFrame) {
  const PinholeCamera cam;
  DoorSignReader reader(DoorSignParams::oblique({"104", "111", "118", "123", "127", "130"}));
  int frames = 0, right = 0, wrong = 0;
  uint32_t seed = 1;
  std::string log;
  for (const std::string num : {"104", "111", "118", "127"})
    for (double range : {1.6, 2.0, 2.4})
      for (double angle : {55.0, 65.0, 72.0}) {
        const cv::Mat img = renderCorridorSign(num, range, -22.0, angle, cam, seed++);
        const auto reads = reader.read(img, &cam);
        ++frames;
        const bool ok = !reads.empty() && reads[0].text == num;
        right += ok;
        wrong += !reads.empty() && reads[0].text != num;
        if (!ok)
          log += num + "@" + std::to_string(range).substr(0, 3) + "m/" +
                 std::to_string(static_cast<int>(angle)) + ":" +
                 (reads.empty() ? "-" : reads[0].text) + " ";
      }
  std::printf("oblique door signs: %d of %d read, %d wrong (%s)\n", right, frames, wrong,
              log.c_str());
  EXPECT_GE(right, frames * 3 / 4) << log;
  EXPECT_LE(wrong, 1) << log;
}
