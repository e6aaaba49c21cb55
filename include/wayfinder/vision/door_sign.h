#pragma once
/// @file Door-number signs: find sign plates in a colour image and read their digits with
/// Tesseract (digits whitelist; binary and grey crops, single-word and single-line page
/// segmentation, voted), and which readings to trust across frames (DoorSignVoter).
///
/// Thread-safety: a DoorSignReader owns one Tesseract engine; use one object per thread.

#include <deque>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>
#include <set>
#include <string>
#include <vector>
#include <wayfinder/core/camera.h>

namespace wayfinder::vision {

/// How signs are found and read.
struct DoorSignParams {
  double min_area_frac = 0.0004;  ///< smallest plate, fraction of the image area
  double max_area_frac = 0.25;    ///< largest plate, fraction of the image area
  double min_aspect = 1.1;        ///< plate width / height, lower bound
  /// A plate whose sides are near vertical (within max_side_tilt_deg: a sign on a wall seen
  /// by an upright camera) may look this narrow (foreshortened at up to ~80 deg).
  double min_aspect_upright = 1.1;
  double max_side_tilt_deg = 20.0;  ///< see min_aspect_upright, deg
  bool close_border = false;  ///< the image border closes outlines it cuts (a plate at the edge)
  /// Four Tesseract passes (binary and grey, single word and single line) instead of two
  /// (single word).
  bool line_passes = false;
  int max_chars = 0;  ///< more character blobs on a candidate: no OCR (a poster); 0: no limit
  /// Also take lines of min_digits..max_digits dark characters on a light ground (no
  /// outline needed) as candidates, at most max_text_lines of them.
  bool text_lines = false;
  int max_text_lines = 6;
  double text_contrast = 15.0;  ///< characters are this much darker than the local mean
  int min_char_px = 8;          ///< smallest character height for text lines, px
  double max_aspect = 5.0;      ///< plate width / height, upper bound
  int ocr_height_px = 96;       ///< plates are rectified to this height before OCR, px
  /// A rectified crop whose characters' centres lie closer than 0.75 x this many text heights
  /// apart is stretched to this spacing (digits have one width: 0.8 for the simulator's
  /// Hershey duplex): steep views whose rectification under-estimated the plate's width
  /// (0: off).
  double char_pitch = 0;
  /// The crop is binarized at this fraction of Otsu's level (below 1: blurred strokes stay
  /// apart; 1: the thin strokes of small, steep plates survive).
  double bin_level = 0.8;
  int min_digits = 2;        ///< a reading needs at least this many digits
  int max_digits = 4;        ///< ... and at most this many
  int min_votes = 1;         ///< OCR passes (of 4: binary and grey, word and line) that must agree
  int min_confidence = 0;    ///< Tesseract word confidence needed, 0..100
  int max_candidates = 8;    ///< OCR at most this many plates per image
  std::string tessdata_dir;  ///< empty: Tesseract's default
  /// Run Tesseract's OpenMP loops on the calling thread (omp_set_max_active_levels(0), for
  /// the whole process): its worker threads mostly spin on these small crops.
  bool single_thread = true;
  std::string whitelist = "0123456789";  ///< characters Tesseract may output
  /// The numbers the building has (the plan's signs): when given, a pass reading any other
  /// number is no vote. Empty: any number.
  std::set<std::string> known_numbers;
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
  /// The reader for signs beside corridors seen at 50-80 deg (`wayfinder sim ocr`,
  /// `sim trial --ocr oblique`): foreshortened upright plates (min_aspect_upright 0.2), plates
  /// cut by the image border, text lines, four passes. The defaults are the plate reader of
  /// earlier rounds, which the trials' localization figures were measured with.
  static DoorSignParams oblique(std::set<std::string> known = {});
};

/// One sign read in an image.
struct DoorSignReading {
  std::string text;                  ///< digits read, e.g. "305"
  int confidence = 0;                ///< Tesseract word confidence of the agreeing passes, 0..100
  int votes = 0;                     ///< OCR passes (of 4) that gave this text
  std::vector<cv::Point2f> corners;  ///< plate corners in the image (tl, tr, br, bl), px
  cv::Rect box;                      ///< bounding box of the plate, px
};

/// Finds sign plates and reads them.
class DoorSignReader {
 public:
  /// Starts Tesseract with the English model; throws IoError if it cannot, InputError if
  /// params are invalid.
  explicit DoorSignReader(const DoorSignParams& params = {});
  ~DoorSignReader();
  DoorSignReader(const DoorSignReader&) = delete;
  DoorSignReader& operator=(const DoorSignReader&) = delete;

  /// Plate candidates: convex quadrilaterals of plate size and shape, strongest first,
  /// corners ordered tl, tr, br, bl (px).
  std::vector<std::vector<cv::Point2f>> findPlates(const cv::Mat& bgr) const;
  /// Text-line candidates alone (see DoorSignParams::text_lines), as quads tl, tr, br, bl.
  std::vector<std::vector<cv::Point2f>> findTextLines(const cv::Mat& gray) const;
  /// Reads every plate found; readings sorted by votes, then confidence, best first. With
  /// the camera's intrinsics an upright plate is rectified to its true aspect (its sides
  /// are vertical in the world, so their image heights give their depths); without them to
  /// the aspect it shows.
  std::vector<DoorSignReading> read(const cv::Mat& bgr, const PinholeCamera* camera = nullptr);
  /// Reads a crop that is one sign (or one line of digits) without plate detection.
  DoorSignReading readCrop(const cv::Mat& bgr_or_gray);

 private:
  DoorSignReading ocr(const cv::Mat& gray_upright);
  struct Impl;
  std::unique_ptr<Impl> impl_;
  DoorSignParams p_;
};

/// Which readings become landmarks: a number must be one the building has (the plan's sign
/// numbers), and either be read confidently (at least `confident_votes` OCR passes agree,
/// Tesseract confidence at least `confident_min_conf`) or be read in at least `min_frames` of the
/// last `window_frames` reading frames.
struct DoorSignVoteParams {
  int min_frames = 2;           ///< frames that must agree
  int window_frames = 5;        ///< ... among this many recent reading frames
  int confident_votes = 3;      ///< this many agreeing passes (of 4) ...
  int confident_min_conf = 60;  ///< ... with this confidence: at once (> 100: never)
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Accepts door-sign readings across frames (DoorSignVoteParams). Not thread-safe.
class DoorSignVoter {
 public:
  /// `known`: the numbers that exist (empty: any). Throws InputError on bad params.
  explicit DoorSignVoter(std::set<std::string> known = {}, const DoorSignVoteParams& params = {});
  /// The readings of one reading frame -> those accepted now.
  std::vector<DoorSignReading> update(const std::vector<DoorSignReading>& frame);
  /// Readings rejected so far: unknown numbers / not (yet) confirmed.
  int unknownRejected() const { return unknown_; }
  int unconfirmedRejected() const { return unconfirmed_; }

 private:
  std::set<std::string> known_;
  DoorSignVoteParams p_;
  std::deque<std::set<std::string>> recent_;  ///< numbers read per recent frame
  int unknown_ = 0, unconfirmed_ = 0;
};

}  // namespace wayfinder::vision
