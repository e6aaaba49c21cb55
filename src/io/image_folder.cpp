#include <wayfinder/io/image_folder.h>

#include <wayfinder/core/error.h>
#include <wayfinder/io/tum_dataset.h>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

namespace wayfinder::io {

namespace fs = std::filesystem;

std::string ImageFolderParams::validate() const {
  if (!(fps > 0.0) || !std::isfinite(fps)) return "image folder fps must be > 0";
  if (first < 0) return "image folder first must be >= 0";
  if (count < 0) return "image folder count must be >= 0";
  return "";
}

namespace {

bool isImageName(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".ppm" || ext == ".pgm" ||
         ext == ".bmp" || ext == ".tif" || ext == ".tiff";
}

// Natural order: digit runs compare by value, so frame2 < frame10.
bool naturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) &&
        std::isdigit(static_cast<unsigned char>(b[j]))) {
      size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2]))) ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2]))) ++j2;
      std::string da = a.substr(i, i2 - i), db = b.substr(j, j2 - j);
      da.erase(0, std::min(da.find_first_not_of('0'), da.size()));
      db.erase(0, std::min(db.find_first_not_of('0'), db.size()));
      if (da.size() != db.size()) return da.size() < db.size();
      if (da != db) return da < db;
      i = i2;
      j = j2;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

}  // namespace

ImageFolder ImageFolder::open(const std::string& dir, const ImageFolderParams& params) {
  if (const std::string why = params.validate(); !why.empty()) throw InputError(why);
  if (!fs::is_directory(dir)) throw IoError(dir + ": not a directory");
  ImageFolder f;
  f.dir_ = fs::absolute(dir).lexically_normal().string();
  std::vector<ImageFrame> all;
  if (fs::exists(fs::path(dir) / "rgb.txt")) {
    const TumDataset tum = TumDataset::open(dir);
    f.tum_ = true;
    f.camera_ = tum.camera();
    for (size_t i = 0; i < tum.frames().size(); ++i) {
      const RgbdFrame& fr = tum.frames()[i];
      ImageFrame im;
      im.index = static_cast<int>(i);
      im.t_ns = fr.t_ns;
      fs::path p(fr.rgb_path);
      // TumDataset already joined its folder: a relative path is relative to the working
      // directory, not to dir_ (joining again doubled a relative --dataset).
      im.path = fs::absolute(p).lexically_normal().string();
      im.T_world_cam_gt = fr.T_world_cam_gt;
      all.push_back(std::move(im));
    }
  } else {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.is_regular_file() && isImageName(e.path())) names.push_back(e.path().filename());
    }
    std::sort(names.begin(), names.end(), naturalLess);
    for (size_t i = 0; i < names.size(); ++i) {
      ImageFrame im;
      im.index = static_cast<int>(i);
      im.t_ns = static_cast<TimeNs>(std::llround(static_cast<double>(i) * 1e9 / params.fps));
      im.path = (fs::path(f.dir_) / names[i]).string();
      all.push_back(std::move(im));
    }
  }
  if (all.empty()) throw InputError(dir + ": no images found");
  const size_t first = std::min(all.size(), static_cast<size_t>(params.first));
  size_t last = all.size();
  if (params.count > 0) last = std::min(last, first + static_cast<size_t>(params.count));
  f.frames_.assign(all.begin() + static_cast<std::ptrdiff_t>(first),
                   all.begin() + static_cast<std::ptrdiff_t>(last));
  if (f.frames_.empty()) {
    throw InputError(dir + ": first=" + std::to_string(params.first) + " is past the " +
                     std::to_string(all.size()) + " images");
  }
  return f;
}

bool ImageFolder::hasGroundTruth() const {
  return std::all_of(frames_.begin(), frames_.end(),
                     [](const ImageFrame& f) { return f.T_world_cam_gt.has_value(); });
}

cv::Mat ImageFolder::load(size_t i) const {
  if (i >= frames_.size()) throw InputError("image index " + std::to_string(i) + " out of range");
  cv::Mat im = cv::imread(frames_[i].path, cv::IMREAD_COLOR);
  if (im.empty()) throw IoError(frames_[i].path + ": cannot read image");
  return im;
}

}  // namespace wayfinder::io
