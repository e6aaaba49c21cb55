#pragma once
/// @file A person detector that adapts to the site (EER-ASSL, the VSLAMMPT seed): labelled HOG
/// windows from a run are split into bins; in each bin the most informative samples (expected
/// error reduction ~ uncertainty x diversity) are picked, a linear SVM on HOG is retrained
/// (cv::ml::SVM), evaluated on held-back samples, and the bin is kept (forward learning) if it
/// helped or rolled back if not. Labels come from outside (the tracker's motion evidence, see
/// slam/site_samples.h): the learning is semi-supervised. See docs/crowds.md.

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

namespace wayfinder::vision {

/// Side of OpenCV's default HOG people window, px.
inline constexpr int kPersonWinW = 64, kPersonWinH = 128;

/// HOG of `window` of a grey (CV_8U) image, resized to 64 x 128, in OpenCV's default
/// people-detector layout (3780 values). The window must lie inside the image (asserted).
std::vector<float> personWindowHog(const cv::Mat& grey, const cv::Rect& window);

/// One labelled HOG window.
struct PersonSample {
  std::vector<float> hog;  ///< personWindowHog of the window
  int label = 0;           ///< +1 person, -1 background
  int frame = 0;           ///< frame index (bins are runs of consecutive frames)
  cv::Rect box;            ///< the window in its frame, px
};

/// Linear HOG classifier, score = w . hog + b. Plain value type.
struct LinearHogModel {
  std::vector<float> w;  ///< 3780 weights followed by the bias b (cv::HOGDescriptor layout)
  /// OpenCV's default people SVM (Dalal-Triggs).
  static LinearHogModel openCvDefault();
  /// Signed margin of a sample (asserts matching sizes).
  double score(const std::vector<float>& hog) const;
  bool empty() const { return w.empty(); }
};

/// Writes / reads a model (OpenCV FileStorage YAML, key "hog_svm"). Throw IoError on a
/// missing or unwritable file, InputError on a file without a 3781-value "hog_svm".
void saveLinearHogModel(const LinearHogModel& model, const std::string& path);
LinearHogModel loadLinearHogModel(const std::string& path);

/// Parameters of adaptPersonModel (EER-ASSL).
struct EerAsslParams {
  int bins = 4;                   ///< runs of consecutive frames the samples are split into
  int picks_per_bin = 40;         ///< samples chosen per bin (half positives, half negatives)
  double holdout_fraction = 0.3;  ///< share of each bin held back for evaluation, (0, 1)
  double svm_c = 0.1;             ///< C of the linear SVM
  double min_gain = 0.0;          ///< a bin is kept if the held-back score rises by more than this
  uint64_t seed = 1;              ///< shuffling of the hold-out split
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// What happened to one bin.
struct AsslBinReport {
  int first_frame = 0, last_frame = 0;       ///< frames of the bin
  int candidates = 0, held_back = 0;         ///< samples offered / held back for evaluation
  int picked_pos = 0, picked_neg = 0;        ///< samples chosen by expected error reduction
  double score_before = 0, score_after = 0;  ///< held-back balanced accuracy, current / retrained
  bool kept = false;                         ///< forward (true) or rolled back (false)
};

/// Result of adaptPersonModel.
struct AsslReport {
  LinearHogModel model;  ///< the model after the last kept bin (the initial one if none)
  std::vector<AsslBinReport> bins;
  int kept_bins = 0;
  int training_samples = 0;  ///< samples of the kept bins
};

/// Balanced accuracy ((TPR + TNR) / 2, score > 0 = person) of a model on samples; 0.5 when a
/// class is absent.
double balancedAccuracy(const LinearHogModel& model, const std::vector<PersonSample>& samples);

/// EER-ASSL over `samples` (any order; binned by frame). Starts from `initial` (e.g. the OpenCV
/// default). Per bin: hold back a stratified share (added to the pool every evaluation uses),
/// pick the rest greedily by uncertainty (exp(-|margin| / median |margin|) under the current
/// model) x diversity (HOG distance to the samples already chosen, over its median), retrain a
/// linear SVM on the kept samples plus the picks, keep it if its held-back balanced accuracy
/// beats the current model's by more than min_gain, else roll back. A bin without both labels
/// is rolled back. Throws InputError on bad params or samples of the wrong size. Deterministic.
AsslReport adaptPersonModel(const LinearHogModel& initial, const std::vector<PersonSample>& samples,
                            const EerAsslParams& params);

/// How detections are scored against a ground-truth person-id mask (the simulator's masks/).
struct DetectionEvalParams {
  int min_person_pixels = 1500;   ///< smaller people (far, hidden) are not counted as missed
  int min_person_height_px = 96;  ///< ... nor shorter ones (visible bounding box), px
  double min_box_cover = 0.15;    ///< a match: the person's pixels fill this share of the box
  double min_person_cover = 0.3;  ///< ... and the box holds this share of the person's pixels
};

/// Detection counts of one or more frames.
struct DetectionCounts {
  int detections = 0, true_positives = 0;  ///< boxes, and boxes matched to a distinct person
  int people = 0, found = 0;               ///< countable people, and those matched
  double precision() const;                ///< TP / detections (NaN without detections)
  double recall() const;                   ///< found / people (NaN without people)
  DetectionCounts& operator+=(const DetectionCounts& o);
};

/// Scores boxes (best first) against `ids` (CV_8U, person id per pixel, 0 = none): greedy
/// one-to-one matching; a box matching nobody (or an already matched person) is a false
/// positive. Matches to people too small to count are neither TP nor FP.
DetectionCounts scoreDetections(const std::vector<cv::Rect>& boxes, const cv::Mat& ids,
                                const DetectionEvalParams& params = {});

}  // namespace wayfinder::vision
