#include <wayfinder/vision/door_sign.h>

#include <omp.h>
#include <tesseract/baseapi.h>
#include <tesseract/resultiterator.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>
#include <wayfinder/core/error.h>

namespace wayfinder::vision {
namespace {

// Orders four points tl, tr, br, bl (by sums and differences of coordinates).
std::vector<cv::Point2f> orderCorners(const std::vector<cv::Point2f>& q) {
  std::vector<cv::Point2f> out(4);
  auto sum = [](const cv::Point2f& p) { return p.x + p.y; };
  auto diff = [](const cv::Point2f& p) { return p.y - p.x; };
  out[0] = *std::min_element(q.begin(), q.end(), [&](auto& a, auto& b) { return sum(a) < sum(b); });
  out[2] = *std::max_element(q.begin(), q.end(), [&](auto& a, auto& b) { return sum(a) < sum(b); });
  out[1] =
      *std::min_element(q.begin(), q.end(), [&](auto& a, auto& b) { return diff(a) < diff(b); });
  out[3] =
      *std::max_element(q.begin(), q.end(), [&](auto& a, auto& b) { return diff(a) < diff(b); });
  return out;
}

double dist(const cv::Point2f& a, const cv::Point2f& b) { return std::hypot(a.x - b.x, a.y - b.y); }

// Angle of the segment a-b from the image vertical, deg.
double tiltDeg(const cv::Point2f& a, const cv::Point2f& b) {
  return std::atan2(std::abs(b.x - a.x), std::abs(b.y - a.y)) * 180.0 / M_PI;
}

// The true width / height of an upright plate (vertical sides in the world, camera without
// roll) from its quad tl, tr, br, bl: with the plate's height as the unit, a side of image
// height h lies at depth fy / h and at lateral position (u - cx) / fx times that depth.
double metricAspect(const std::vector<cv::Point2f>& q, const PinholeCamera& cam) {
  const double hl = std::max(1.0, dist(q[0], q[3])), hr = std::max(1.0, dist(q[1], q[2]));
  const double zl = cam.fy / hl, zr = cam.fy / hr;
  const double xl = (0.5 * (q[0].x + q[3].x) - cam.cx) / cam.fx * zl;
  const double xr = (0.5 * (q[1].x + q[2].x) - cam.cx) / cam.fx * zr;
  return std::hypot(xr - xl, zr - zl);
}

}  // namespace

std::string DoorSignParams::validate() const {
  if (!(min_area_frac > 0 && max_area_frac > min_area_frac && max_area_frac <= 1))
    return "need 0 < min_area_frac < max_area_frac <= 1";
  if (!(min_aspect > 0 && max_aspect > min_aspect)) return "need 0 < min_aspect < max_aspect";
  if (!(min_aspect_upright > 0 && min_aspect_upright <= min_aspect))
    return "need 0 < min_aspect_upright <= min_aspect";
  if (!(max_side_tilt_deg >= 0 && max_side_tilt_deg < 45))
    return "need 0 <= max_side_tilt_deg < 45";
  if (ocr_height_px < 16) return "ocr_height_px must be >= 16";
  if (min_digits < 1 || max_digits < min_digits) return "need 1 <= min_digits <= max_digits";
  if (min_confidence < 0 || min_confidence > 100) return "min_confidence must be in 0..100";
  if (min_votes < 1 || min_votes > 4) return "min_votes must be in 1..4";
  if (max_candidates < 1) return "max_candidates must be >= 1";
  return {};
}

DoorSignParams DoorSignParams::oblique(std::set<std::string> known) {
  DoorSignParams p;
  p.min_aspect_upright = 0.2;
  p.close_border = true;
  p.line_passes = true;
  p.text_lines = true;
  p.max_chars = 2 * p.max_digits;
  p.char_pitch = 0.7;
  p.bin_level = 1.0;
  p.known_numbers = std::move(known);
  return p;
}

struct DoorSignReader::Impl {
  tesseract::TessBaseAPI api;
};

DoorSignReader::DoorSignReader(const DoorSignParams& params)
    : impl_(std::make_unique<Impl>()), p_(params) {
  if (auto e = p_.validate(); !e.empty()) throw InputError("door sign params: " + e);
  // Tesseract's LSTM runs OpenMP parallel loops; on a few short crops per frame the worker
  // threads spend most of their time spinning and waking (measured: ~70 % of the reader's
  // process CPU). No nested parallelism: every parallel region runs on the calling thread.
  if (p_.single_thread) omp_set_max_active_levels(0);
  if (impl_->api.Init(p_.tessdata_dir.empty() ? nullptr : p_.tessdata_dir.c_str(), "eng",
                      tesseract::OEM_LSTM_ONLY) != 0)
    throw IoError("Tesseract could not load the English model (tesseract-ocr-eng installed?)");
  impl_->api.SetVariable("tessedit_char_whitelist", p_.whitelist.c_str());
  impl_->api.SetVariable("debug_file", "/dev/null");
}

DoorSignReader::~DoorSignReader() {
  if (impl_) impl_->api.End();
}

std::vector<std::vector<cv::Point2f>> DoorSignReader::findPlates(const cv::Mat& bgr) const {
  cv::Mat gray;
  if (bgr.channels() == 3)
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  else
    gray = bgr;
  const double area = double(gray.cols) * gray.rows;
  struct Cand {
    std::vector<cv::Point2f> q;
    double score;
  };
  std::vector<Cand> cands;
  // Plates are uniform patches with a strong outline: edges, closed, then contours.
  cv::Mat edges;
  cv::GaussianBlur(gray, edges, cv::Size(3, 3), 0);
  cv::Canny(edges, edges, 40, 120);
  cv::dilate(edges, edges, cv::Mat(), cv::Point(-1, -1), 1);
  // The image border closes outlines it cuts: a plate at the edge of the view (the closest,
  // largest views of a sign beside a corridor) still gives a quadrilateral.
  if (p_.close_border) {
    edges.row(0).setTo(255);
    edges.row(edges.rows - 1).setTo(255);
    edges.col(0).setTo(255);
    edges.col(edges.cols - 1).setTo(255);
  }
  auto consider = [&](const std::vector<cv::Point>& c) {
    const double a = cv::contourArea(c);
    if (a < p_.min_area_frac * area || a > p_.max_area_frac * area) return;
    std::vector<cv::Point> poly;
    cv::approxPolyDP(c, poly, 0.04 * cv::arcLength(c, true), true);
    if (poly.size() != 4 || !cv::isContourConvex(poly)) return;
    std::vector<cv::Point2f> q(poly.begin(), poly.end());
    q = orderCorners(q);
    const double w = 0.5 * (dist(q[0], q[1]) + dist(q[3], q[2]));
    const double hl = dist(q[0], q[3]), hr = dist(q[1], q[2]);
    const double h = 0.5 * (hl + hr);
    // Seen obliquely on a wall a plate is a narrow trapezoid with vertical sides.
    const bool upright = tiltDeg(q[0], q[3]) <= p_.max_side_tilt_deg &&
                         tiltDeg(q[1], q[2]) <= p_.max_side_tilt_deg &&
                         std::max(hl, hr) < 2.0 * std::min(hl, hr);
    const double lo = upright ? p_.min_aspect_upright : p_.min_aspect;
    if (h < 6 || w / h < lo || w / h > p_.max_aspect) return;
    // Prefer plates with contrast inside (text) and compact shapes.
    cv::Mat mask = cv::Mat::zeros(gray.size(), CV_8U);
    cv::fillConvexPoly(mask, poly, 255);
    cv::Scalar mean, sd;
    cv::meanStdDev(gray, mean, sd, mask);
    const double fill = a / (w * h);
    cands.push_back({q, sd[0] * fill});
  };
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(edges, contours, cv::RETR_LIST, cv::CHAIN_APPROX_SIMPLE);
  for (const auto& c : contours) consider(c);
  std::sort(cands.begin(), cands.end(), [](auto& a, auto& b) { return a.score > b.score; });
  // Drop near-duplicates (inner and outer outline of the same plate).
  std::vector<std::vector<cv::Point2f>> out;
  for (const auto& c : cands) {
    const cv::Rect r = cv::boundingRect(c.q);
    bool dup = false;
    for (const auto& o : out) {
      const cv::Rect ro = cv::boundingRect(o);
      const double inter = (r & ro).area();
      if (inter > 0.6 * std::min(r.area(), ro.area())) dup = true;
    }
    if (!dup) out.push_back(c.q);
    if (static_cast<int>(out.size()) >= p_.max_candidates) break;
  }
  if (!p_.text_lines) return out;
  // Lines of 2-4 dark characters on a light ground, where no outline closed (a plate's
  // border lost in blur or merged with a door frame at a steep angle; numbers printed
  // straight on a wall).
  for (auto& t : findTextLines(gray)) {
    const cv::Rect r = cv::boundingRect(t);
    bool dup = false;
    for (const auto& o : out) {
      const cv::Rect ro = cv::boundingRect(o);
      // Inside a plate candidate of about its size (the plate around these characters); a
      // much larger candidate (a door, a wall, the corridor's far end) does not hide it.
      if ((r & ro).area() > 0.6 * r.area() && ro.area() < 6.0 * r.area()) dup = true;
    }
    if (!dup) out.push_back(std::move(t));
    if (static_cast<int>(out.size()) >= p_.max_candidates + p_.max_text_lines) break;
  }
  return out;
}

std::vector<std::vector<cv::Point2f>> DoorSignReader::findTextLines(const cv::Mat& gray) const {
  cv::Mat dark;
  cv::adaptiveThreshold(gray, dark, 255, cv::ADAPTIVE_THRESH_MEAN_C, cv::THRESH_BINARY_INV, 31,
                        p_.text_contrast);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(dark, labels, stats, centroids, 8);
  struct Blob {
    int x, y, w, h, area;
  };
  std::vector<Blob> blobs;
  const int max_h = gray.rows / 3;
  for (int i = 1; i < n; ++i) {
    const Blob b{stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                 stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT),
                 stats.at<int>(i, cv::CC_STAT_AREA)};
    if (b.h < p_.min_char_px || b.h > max_h || b.w > 1.3 * b.h) continue;
    if (b.area < 0.12 * b.w * b.h && b.w > 3) continue;
    blobs.push_back(b);
  }
  std::sort(blobs.begin(), blobs.end(), [](const Blob& a, const Blob& b) { return a.x < b.x; });
  // Chains of neighbours of similar height on one line, left to right.
  std::vector<char> used(blobs.size(), 0);
  std::vector<std::vector<cv::Point2f>> lines;
  for (size_t i = 0; i < blobs.size(); ++i) {
    if (used[i]) continue;
    std::vector<size_t> chain = {i};
    for (size_t j = i + 1; j < blobs.size(); ++j) {
      const Blob& l = blobs[chain.back()];
      const Blob& b = blobs[j];
      const double h = std::max(l.h, b.h);
      if (b.x > l.x + l.w + 1.0 * h) break;
      const double dc = std::abs((b.y + 0.5 * b.h) - (l.y + 0.5 * l.h));
      if (used[j] || b.x < l.x + 0.5 * l.w || dc > 0.25 * h || b.h < 0.75 * l.h || b.h > 1.33 * l.h)
        continue;
      chain.push_back(j);
    }
    if (static_cast<int>(chain.size()) < p_.min_digits ||
        static_cast<int>(chain.size()) > p_.max_digits)
      continue;
    for (size_t k : chain) used[k] = 1;
    const Blob& f = blobs[chain.front()];
    const Blob& e = blobs[chain.back()];
    // Light ground: the band around the characters is much brighter than their strokes.
    const double hh = 0.5 * (f.h + e.h);
    cv::Rect box(f.x, std::min(f.y, e.y), e.x + e.w - f.x, std::max(f.y + f.h, e.y + e.h));
    box.height -= box.y;
    const cv::Rect ring =
        (box + cv::Size(int(0.6 * hh), int(0.5 * hh)) - cv::Point(int(0.3 * hh), int(0.25 * hh))) &
        cv::Rect(0, 0, gray.cols, gray.rows);
    const cv::Mat roi_dark = dark(ring), roi = gray(ring);
    const double ink = cv::mean(roi, roi_dark)[0];
    cv::Mat paper_mask;
    cv::bitwise_not(roi_dark, paper_mask);
    const double paper = cv::mean(roi, paper_mask)[0];
    if (paper - ink < 2 * p_.text_contrast || cv::countNonZero(roi_dark) > 0.6 * ring.area())
      continue;
    // The quad: the lines through the first and last characters' tops and bottoms (a
    // perspective view of an upright line of text), widened by a margin.
    // read() trims 8 % of the width and 12 % of the height inside a plate's outline: the
    // quad is widened by as much beyond the margins wanted around the characters.
    const double cx = 0.5 * (f.x + e.x + e.w);
    const double half = (0.5 * (e.x + e.w - f.x) + 0.3 * hh) / 0.84;
    const float xl = static_cast<float>(cx - half), xr = static_cast<float>(cx + half);
    const double cf = f.y + 0.5 * f.h, ce = e.y + 0.5 * e.h;
    const double hf = 0.85 * f.h / 0.76, he = 0.85 * e.h / 0.76;
    lines.push_back({{xl, static_cast<float>(cf - hf)},
                     {xr, static_cast<float>(ce - he)},
                     {xr, static_cast<float>(ce + he)},
                     {xl, static_cast<float>(cf + hf)}});
    if (static_cast<int>(lines.size()) >= p_.max_text_lines) break;
  }
  return lines;
}

DoorSignReading DoorSignReader::ocr(const cv::Mat& gray) {
  // Binarize (dark text on light), then keep only character-like blobs: tall enough, not
  // touching the crop border (plate outline, door frame), and crop to them with a white
  // margin. Tesseract's confidence says little on small signs; agreement between a
  // single-word and a raw-line pass says more.
  cv::Mat norm;
  cv::normalize(gray, norm, 0, 255, cv::NORM_MINMAX);
  cv::Mat bin;
  const double otsu = cv::threshold(norm, bin, 0, 255, cv::THRESH_BINARY_INV | cv::THRESH_OTSU);
  if (cv::mean(bin)[0] > 128) {  // light text on a dark plate
    cv::bitwise_not(norm, norm);
    cv::threshold(norm, bin, 0, 255, cv::THRESH_BINARY_INV | cv::THRESH_OTSU);
  }
  cv::Mat clean;
  cv::Rect text_box;
  int chars = 0;
  double first = 0, last = 0;  // the first and last characters' centres, px
  int tallest = 1;             // the tallest character's height, px
  auto segment = [&] {
    cv::threshold(norm, bin, p_.bin_level * otsu, 255, cv::THRESH_BINARY_INV);
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(bin, labels, stats, centroids, 8);
    clean = cv::Mat(bin.size(), CV_8U, cv::Scalar(255));
    text_box = {};
    chars = 0;
    first = 1e9;
    last = -1e9;
    tallest = 1;
    for (int i = 1; i < n; ++i) {
      const int x = stats.at<int>(i, cv::CC_STAT_LEFT), y = stats.at<int>(i, cv::CC_STAT_TOP);
      const int w = stats.at<int>(i, cv::CC_STAT_WIDTH), h = stats.at<int>(i, cv::CC_STAT_HEIGHT);
      const bool touches = x <= 0 || y <= 0 || x + w >= bin.cols || y + h >= bin.rows;
      if (touches || h < 0.25 * bin.rows || h > 0.95 * bin.rows) continue;
      clean.setTo(0, labels == i);
      ++chars;
      first = std::min(first, x + 0.5 * w);
      last = std::max(last, x + 0.5 * w);
      tallest = std::max(tallest, h);
      text_box = text_box.area() ? (text_box | cv::Rect(x, y, w, h)) : cv::Rect(x, y, w, h);
    }
  };
  segment();
  // Characters much closer together than a number's usual spacing: the rectification
  // under-estimated the plate's width (a steep view, whose depth across the plate the side
  // heights hardly show). Stretch the crop to the usual spacing, once.
  const double pitch = chars > 1 ? (last - first) / (chars - 1) : 0;
  if (p_.char_pitch > 0 && chars > 1 && pitch < 0.75 * p_.char_pitch * tallest) {
    const double sx = std::min(3.0, p_.char_pitch * tallest / std::max(1.0, pitch));
    cv::resize(norm, norm, cv::Size(static_cast<int>(std::lround(norm.cols * sx)), norm.rows), 0, 0,
               cv::INTER_CUBIC);
    segment();
  }
  DoorSignReading best;
  // No character-like blob, or too many for a number (a poster's text): no OCR.
  if (chars == 0 || (p_.max_chars > 0 && chars > p_.max_chars)) return best;
  const int m = std::max(8, text_box.height / 2);
  cv::Mat clean_img, gray_img;
  cv::copyMakeBorder(clean(text_box), clean_img, m, m, m, m, cv::BORDER_CONSTANT, cv::Scalar(255));
  cv::copyMakeBorder(norm(text_box), gray_img, m, m, m, m, cv::BORDER_REPLICATE);
  struct Vote {
    int count = 0, word = 0;
    double conf = 0;
  };
  // Four passes: the cleaned binary and the grey crop, each as a single word and as a
  // single line (the word mode misses a serif 1 as 4, the line mode a 3 as 5 at times).
  std::map<std::string, Vote> votes;
  for (const cv::Mat& img : {clean_img, gray_img}) {
    for (auto psm : {tesseract::PSM_SINGLE_WORD, tesseract::PSM_SINGLE_LINE}) {
      if (psm == tesseract::PSM_SINGLE_LINE && !p_.line_passes) continue;
      impl_->api.SetPageSegMode(psm);
      impl_->api.SetImage(img.data, img.cols, img.rows, 1, static_cast<int>(img.step));
      impl_->api.SetSourceResolution(300);
      std::string digits;
      if (char* text = impl_->api.GetUTF8Text()) {
        for (const char* c = text; *c; ++c)
          if (std::isdigit(static_cast<unsigned char>(*c))) digits += *c;
        delete[] text;
      }
      if (digits.empty()) continue;
      // A number the building does not have is no vote (when the numbers are known).
      if (!p_.known_numbers.empty() && !p_.known_numbers.count(digits)) continue;
      float conf = 0;
      if (tesseract::ResultIterator* it = impl_->api.GetIterator()) {
        if (!it->Empty(tesseract::RIL_WORD)) conf = it->Confidence(tesseract::RIL_WORD);
        delete it;
      }
      votes[digits].count += 1;
      votes[digits].word += psm == tesseract::PSM_SINGLE_WORD;
      votes[digits].conf += conf;
    }
  }
  // Most passes; on a tie the more word-mode passes, then the higher mean confidence.
  int best_word = -1;
  for (const auto& [text, v] : votes) {
    const int conf = static_cast<int>(std::lround(v.conf / v.count));
    if (v.count > best.votes || (v.count == best.votes && v.word > best_word) ||
        (v.count == best.votes && v.word == best_word && conf > best.confidence)) {
      best.text = text;
      best.votes = v.count;
      best.confidence = conf;
      best_word = v.word;
    }
  }
  return best;
}

DoorSignReading DoorSignReader::readCrop(const cv::Mat& img) {
  cv::Mat gray;
  if (img.channels() == 3)
    cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  else
    gray = img;
  const double s = double(p_.ocr_height_px) / std::max(1, gray.rows);
  cv::Mat up;
  cv::resize(gray, up, cv::Size(), s, s, s > 1 ? cv::INTER_CUBIC : cv::INTER_AREA);
  DoorSignReading r = ocr(up);
  r.box = cv::Rect(0, 0, img.cols, img.rows);
  return r;
}

std::vector<DoorSignReading> DoorSignReader::read(const cv::Mat& bgr, const PinholeCamera* camera) {
  std::vector<DoorSignReading> out;
  cv::Mat gray;
  if (bgr.channels() == 3)
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  else
    gray = bgr;
  for (const auto& q : findPlates(gray)) {
    const double w = 0.5 * (dist(q[0], q[1]) + dist(q[3], q[2]));
    const double h = 0.5 * (dist(q[0], q[3]) + dist(q[1], q[2]));
    const bool vertical_sides =
        tiltDeg(q[0], q[3]) <= p_.max_side_tilt_deg && tiltDeg(q[1], q[2]) <= p_.max_side_tilt_deg;
    const double aspect =
        camera && vertical_sides ? std::clamp(metricAspect(q, *camera), 0.8, p_.max_aspect) : w / h;
    const int H = p_.ocr_height_px;
    const int W = std::max(H, static_cast<int>(std::lround(H * aspect)));
    // Rectify, trimming 8 % inside the outline so that the plate border is not read.
    const float mx = 0.08f * W, my = 0.12f * H;
    const std::vector<cv::Point2f> dst = {
        {-mx, -my}, {W + mx, -my}, {W + mx, H + my}, {-mx, H + my}};
    const cv::Mat M = cv::getPerspectiveTransform(q, dst);
    cv::Mat upright;
    cv::warpPerspective(gray, upright, M, cv::Size(W, H), cv::INTER_CUBIC, cv::BORDER_REPLICATE);
    DoorSignReading r = ocr(upright);
    const int n = static_cast<int>(r.text.size());
    if (n < p_.min_digits || n > p_.max_digits || r.votes < p_.min_votes ||
        r.confidence < p_.min_confidence)
      continue;
    r.corners = q;
    r.box = cv::boundingRect(q) & cv::Rect(0, 0, gray.cols, gray.rows);
    // The same number on an overlapping candidate (a plate and its text line): once.
    bool dup = false;
    for (auto& o : out)
      if (o.text == r.text && (o.box & r.box).area() > 0.3 * std::min(o.box.area(), r.box.area())) {
        dup = true;
        if (r.votes > o.votes || (r.votes == o.votes && r.confidence > o.confidence)) o = r;
      }
    if (!dup) out.push_back(std::move(r));
  }
  std::sort(out.begin(), out.end(), [](const DoorSignReading& a, const DoorSignReading& b) {
    return a.votes != b.votes ? a.votes > b.votes : a.confidence > b.confidence;
  });
  return out;
}

std::string DoorSignVoteParams::validate() const {
  if (min_frames < 1) return "min_frames must be >= 1";
  if (window_frames < min_frames) return "window_frames must be >= min_frames";
  if (confident_min_conf < 0 || confident_votes < 1)
    return "need confident_votes >= 1, confident_min_conf >= 0";
  return {};
}

DoorSignVoter::DoorSignVoter(std::set<std::string> known, const DoorSignVoteParams& params)
    : known_(std::move(known)), p_(params) {
  if (auto e = p_.validate(); !e.empty()) throw InputError("door sign votes: " + e);
}

std::vector<DoorSignReading> DoorSignVoter::update(const std::vector<DoorSignReading>& frame) {
  std::set<std::string> now;
  std::vector<const DoorSignReading*> cand;
  for (const auto& r : frame) {
    if (r.text.empty()) continue;
    if (!known_.empty() && !known_.count(r.text)) {
      ++unknown_;
      continue;
    }
    if (now.insert(r.text).second) cand.push_back(&r);
  }
  recent_.push_back(now);
  while (static_cast<int>(recent_.size()) > p_.window_frames) recent_.pop_front();
  std::vector<DoorSignReading> out;
  for (const DoorSignReading* r : cand) {
    int frames = 0;
    for (const auto& f : recent_) frames += f.count(r->text) > 0;
    const bool confident = r->votes >= p_.confident_votes && r->confidence >= p_.confident_min_conf;
    if (confident || frames >= p_.min_frames)
      out.push_back(*r);
    else
      ++unconfirmed_;
  }
  return out;
}

}  // namespace wayfinder::vision
