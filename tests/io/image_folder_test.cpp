#include <gtest/gtest.h>

#include <wayfinder/core/error.h>
#include <wayfinder/io/image_folder.h>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "wf_test_data.h"
#include "wf_paths.h"

namespace fs = std::filesystem;
using wayfinder::io::ImageFolder;

namespace {
fs::path tempDir(const std::string& name) {
  const fs::path d = fs::path(WAYFINDER_BINARY_DIR) / "test_tmp" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
}  // namespace

TEST(ImageFolder, NaturalOrderAndStamps) {
  const fs::path d = tempDir("image_folder_order");
  for (const char* n : {"f10.png", "f2.png", "f1.png"}) {
    cv::imwrite((d / n).string(), cv::Mat(8, 12, CV_8UC3, cv::Scalar(1, 2, 3)));
  }
  std::FILE* f = std::fopen((d / "notes.txt").c_str(), "w");
  std::fputs("not an image", f);
  std::fclose(f);
  wayfinder::io::ImageFolderParams p;
  p.fps = 2.0;
  const ImageFolder folder = ImageFolder::open(d.string(), p);
  ASSERT_EQ(folder.size(), 3u);
  EXPECT_EQ(fs::path(folder.frames()[0].path).filename(), "f1.png");
  EXPECT_EQ(fs::path(folder.frames()[1].path).filename(), "f2.png");
  EXPECT_EQ(fs::path(folder.frames()[2].path).filename(), "f10.png");
  EXPECT_EQ(folder.frames()[2].t_ns, 1'000'000'000);
  EXPECT_FALSE(folder.isTum());
  EXPECT_FALSE(folder.hasGroundTruth());
  const cv::Mat im = folder.load(1);
  EXPECT_EQ(im.cols, 12);
  EXPECT_EQ(im.type(), CV_8UC3);

  p.first = 1;
  p.count = 1;
  const ImageFolder one = ImageFolder::open(d.string(), p);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one.frames()[0].index, 1);
}

TEST(ImageFolder, Errors) {
  EXPECT_THROW(ImageFolder::open("/nonexistent/dir"), wayfinder::IoError);
  const fs::path d = tempDir("image_folder_empty");
  EXPECT_THROW(ImageFolder::open(d.string()), wayfinder::InputError);
  wayfinder::io::ImageFolderParams p;
  p.fps = 0;
  EXPECT_THROW(ImageFolder::open(d.string(), p), wayfinder::InputError);
}

TEST(ImageFolder, NordlandFolder) {
  WF_REQUIRE_DATA("nordland_64x32/summer");
  const ImageFolder f = ImageFolder::open(data_path);
  EXPECT_EQ(f.size(), 1800u);
  EXPECT_EQ(fs::path(f.frames()[0].path).filename(), "images-00010.png");
  EXPECT_EQ(fs::path(f.frames()[1799].path).filename(), "images-18000.png");
  const cv::Mat im = f.load(0);
  EXPECT_EQ(im.cols, 64);
  EXPECT_EQ(im.rows, 32);
}

TEST(ImageFolder, TumFolderThroughTumDataset) {
  WF_REQUIRE_DATA("tum_fr3_sitting_static_short");
  const ImageFolder f = ImageFolder::open(data_path);
  EXPECT_TRUE(f.isTum());
  ASSERT_TRUE(f.camera().has_value());
  EXPECT_NEAR(f.camera()->fx, 535.4, 1e-9);
  EXPECT_GT(f.size(), 100u);
  int with_gt = 0;
  for (const auto& fr : f.frames()) with_gt += fr.T_world_cam_gt.has_value();
  EXPECT_GT(with_gt, 100);
  EXPECT_EQ(f.load(0).cols, 640);
}

TEST(ImageFolder, TumFolderByRelativePath) {
  WF_REQUIRE_DATA("tum_fr3_sitting_static_short");
  // Open the folder relative to its parent directory: image paths must not be doubled.
  const std::filesystem::path abs = std::filesystem::absolute(data_path);
  const std::filesystem::path cwd = std::filesystem::current_path();
  std::filesystem::current_path(abs.parent_path());
  const ImageFolder f = ImageFolder::open(abs.filename().string());
  std::filesystem::current_path(cwd);
  ASSERT_GT(f.size(), 0u);
  // Compare canonical paths: the data directory may be reached through a symlink.
  ASSERT_TRUE(std::filesystem::exists(f.frames()[0].path)) << f.frames()[0].path;
  const std::string frame = std::filesystem::canonical(f.frames()[0].path).string();
  EXPECT_EQ(frame.rfind(std::filesystem::canonical(abs).string() + "/", 0), 0u) << frame;
  EXPECT_EQ(f.load(0).cols, 640);
}
