#pragma once
/// @file The bag-of-words loop detector for slam::LoopCloser: each new keyframe's ORB
/// descriptors become a TF-IDF vector over our vocabulary; PlaceRecognizer finds older
/// keyframes scoring at least as well as the keyframe's own covisible neighbours, grouped by
/// covisibility; LoopConsistencyChecker keeps only candidates seen by consecutive keyframes.

#include <memory>
#include <string>
#include <vector>
#include <wayfinder/place/place_index.h>
#include <wayfinder/place/vocabulary.h>
#include <wayfinder/slam/loop_closer.h>

namespace wayfinder::place {

/// Parameters of BowLoopDetector.
struct BowLoopDetectorParams {
  PlaceRecognizerParams recognizer;
  LoopConsistencyParams consistency;
  int min_keyframe_gap = 20;  ///< candidates must be at least this many keyframes older
  double min_score = 0.01;    ///< floor of the L1 score a candidate needs, 0 .. 1
  int levels_up = 2;          ///< direct-index level above the words
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// Loop detector over a vocabulary. Thread-safety: as slam::LoopDetector (one thread).
class BowLoopDetector : public slam::LoopDetector {
 public:
  /// Throws InputError on invalid params or an empty vocabulary.
  BowLoopDetector(std::shared_ptr<const Vocabulary> vocabulary,
                  const BowLoopDetectorParams& params = {});
  std::vector<slam::KeyFrameId> detect(const slam::Map& map, slam::KeyFrameId kf) override;
  void loopClosed(slam::KeyFrameId kf) override;
  /// The index of every keyframe seen so far (erased keyframes included).
  const PlaceIndex& index() const { return index_; }

 private:
  std::shared_ptr<const Vocabulary> vocabulary_;
  BowLoopDetectorParams params_;
  PlaceIndex index_;
  const slam::Map* map_ = nullptr;  ///< set during detect() only
  PlaceRecognizer recognizer_;
  LoopConsistencyChecker consistency_;
};

}  // namespace wayfinder::place
