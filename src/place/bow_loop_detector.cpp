#include <wayfinder/place/bow_loop_detector.h>

#include <algorithm>
#include <set>
#include <sstream>
#include <wayfinder/core/error.h>

namespace wayfinder::place {

std::string BowLoopDetectorParams::validate() const {
  std::ostringstream os;
  os << recognizer.validate() << consistency.validate();
  if (min_keyframe_gap < 1) os << "min_keyframe_gap must be >= 1; ";
  if (!(min_score >= 0 && min_score <= 1)) os << "min_score must be in [0, 1]; ";
  if (levels_up < 0) os << "levels_up must be >= 0; ";
  return os.str();
}

namespace {
const BowLoopDetectorParams& checked(const BowLoopDetectorParams& p) {
  if (auto err = p.validate(); !err.empty()) throw InputError("BowLoopDetectorParams: " + err);
  return p;
}
}  // namespace

BowLoopDetector::BowLoopDetector(std::shared_ptr<const Vocabulary> vocabulary,
                                 const BowLoopDetectorParams& params)
    : vocabulary_(std::move(vocabulary)),
      params_(checked(params)),
      recognizer_(
          index_,
          [this](KeyframeId id, int n) {
            std::vector<KeyframeId> out;
            if (!map_) return out;
            if (const slam::KeyFrame* k = map_->keyFrame(static_cast<slam::KeyFrameId>(id)))
              for (slam::KeyFrameId nb : k->bestCovisible(n)) out.push_back(nb);
            return out;
          },
          params.recognizer),
      consistency_(
          [this](KeyframeId id, int n) {
            std::vector<KeyframeId> out;
            if (!map_) return out;
            if (const slam::KeyFrame* k = map_->keyFrame(static_cast<slam::KeyFrameId>(id)))
              for (slam::KeyFrameId nb : k->bestCovisible(n)) out.push_back(nb);
            return out;
          },
          params.consistency) {
  if (!vocabulary_ || vocabulary_->empty())
    throw InputError("loop detector: the vocabulary is empty");
}

std::vector<slam::KeyFrameId> BowLoopDetector::detect(const slam::Map& map, slam::KeyFrameId kf) {
  const slam::KeyFrame* k = map.keyFrame(kf);
  if (!k) return {};
  map_ = &map;
  // Features on people are not part of the place.
  cv::Mat desc;
  for (size_t i = 0; i < k->features.size(); ++i)
    if (!k->features.dynamic[i]) desc.push_back(k->features.descriptors.row(static_cast<int>(i)));
  FeatureVector fv;
  BowVector bow = vocabulary_->transform(desc, &fv, params_.levels_up);
  // The bar: the lowest score of the keyframe's own covisible neighbours.
  std::set<KeyframeId> exclude{static_cast<KeyframeId>(kf)};
  double min_score = 1.0;
  bool any_neighbour = false;
  for (const auto& [nb, w] : k->covisibility) {
    (void)w;
    exclude.insert(static_cast<KeyframeId>(nb));
    if (index_.contains(static_cast<KeyframeId>(nb))) {
      min_score = std::min(min_score, l1Score(bow, index_.bow(static_cast<KeyframeId>(nb))));
      any_neighbour = true;
    }
  }
  if (!any_neighbour) min_score = 0.0;
  min_score = std::max(min_score, params_.min_score);
  for (KeyframeId id : index_.ids())
    if (static_cast<slam::KeyFrameId>(id) > kf - params_.min_keyframe_gap) exclude.insert(id);
  std::vector<PlaceCandidate> cands = recognizer_.loopCandidates(bow, exclude, min_score);
  std::erase_if(cands, [&](const PlaceCandidate& c) {
    return !map.keyFrame(static_cast<slam::KeyFrameId>(c.keyframe));
  });
  const std::vector<PlaceCandidate> consistent = consistency_.update(cands);
  index_.add(static_cast<KeyframeId>(kf), std::move(bow), std::move(fv));
  map_ = nullptr;
  std::vector<slam::KeyFrameId> out;
  for (const PlaceCandidate& c : consistent)
    out.push_back(static_cast<slam::KeyFrameId>(c.keyframe));
  return out;
}

void BowLoopDetector::loopClosed(slam::KeyFrameId kf) {
  (void)kf;
  consistency_.reset();
}

}  // namespace wayfinder::place
