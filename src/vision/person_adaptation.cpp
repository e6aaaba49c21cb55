#include <wayfinder/vision/person_adaptation.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ml.hpp>
#include <opencv2/objdetect.hpp>
#include <random>
#include <wayfinder/core/error.h>

namespace wayfinder::vision {

namespace {
const cv::HOGDescriptor& defaultHog() {
  static const cv::HOGDescriptor hog;  // 64x128, 8x8 cells, 16x16 blocks: 3780 values
  return hog;
}
size_t hogSize() { return defaultHog().getDescriptorSize(); }

double sqDist(const std::vector<float>& a, const std::vector<float>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double d = static_cast<double>(a[i]) - b[i];
    s += d * d;
  }
  return s;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

/// Greedy expected-error-reduction picks of `want` samples of one label from `pool`.
std::vector<size_t> pickInformative(const LinearHogModel& model,
                                    const std::vector<const PersonSample*>& pool,
                                    const std::vector<const PersonSample*>& chosen_before,
                                    int want) {
  std::vector<size_t> picked;
  if (pool.empty() || want <= 0) return picked;
  std::vector<double> margin(pool.size());
  for (size_t i = 0; i < pool.size(); ++i) margin[i] = std::abs(model.score(pool[i]->hog));
  const double m_scale = std::max(1e-6, median(margin));
  std::vector<double> uncertainty(pool.size());
  for (size_t i = 0; i < pool.size(); ++i) uncertainty[i] = std::exp(-margin[i] / m_scale);
  // Distance of each candidate to the nearest sample chosen so far (kept bins and this bin).
  std::vector<double> nearest(pool.size(), std::numeric_limits<double>::infinity());
  for (const auto* c : chosen_before)
    for (size_t i = 0; i < pool.size(); ++i)
      nearest[i] = std::min(nearest[i], sqDist(pool[i]->hog, c->hog));
  // Diversity scale: median distance between pool samples (a cheap sample of pairs).
  std::vector<double> pair_d;
  for (size_t i = 1; i < pool.size() && pair_d.size() < 200; ++i)
    pair_d.push_back(std::sqrt(sqDist(pool[i]->hog, pool[i - 1]->hog)));
  const double d_scale = std::max(1e-6, median(pair_d));
  std::vector<uint8_t> used(pool.size(), 0);
  for (int k = 0; k < want && static_cast<size_t>(k) < pool.size(); ++k) {
    double best = -1;
    size_t bi = 0;
    for (size_t i = 0; i < pool.size(); ++i) {
      if (used[i]) continue;
      const double div =
          std::isfinite(nearest[i]) ? std::min(2.0, std::sqrt(nearest[i]) / d_scale) : 2.0;
      const double v = uncertainty[i] * div;
      if (v > best) best = v, bi = i;
    }
    used[bi] = 1;
    picked.push_back(bi);
    for (size_t i = 0; i < pool.size(); ++i)
      if (!used[i]) nearest[i] = std::min(nearest[i], sqDist(pool[i]->hog, pool[bi]->hog));
  }
  return picked;
}

LinearHogModel trainLinearSvm(const std::vector<const PersonSample*>& train, double c) {
  const int n = static_cast<int>(train.size()), dim = static_cast<int>(hogSize());
  cv::Mat x(n, dim, CV_32F), y(n, 1, CV_32S);
  for (int i = 0; i < n; ++i) {
    std::copy(train[i]->hog.begin(), train[i]->hog.end(), x.ptr<float>(i));
    y.at<int>(i) = train[i]->label > 0 ? 1 : -1;
  }
  auto svm = cv::ml::SVM::create();
  svm->setType(cv::ml::SVM::C_SVC);
  svm->setKernel(cv::ml::SVM::LINEAR);
  svm->setC(c);
  svm->setTermCriteria(
      cv::TermCriteria(cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS, 2000, 1e-4));
  svm->train(x, cv::ml::ROW_SAMPLE, y);
  const cv::Mat sv = svm->getSupportVectors();  // linear: one compressed vector
  cv::Mat alpha, svidx;
  const double rho = svm->getDecisionFunction(0, alpha, svidx);
  WF_ASSERT(sv.rows == 1 && sv.cols == dim && sv.type() == CV_32F, "linear SVM: one vector");
  LinearHogModel m;
  m.w.assign(sv.ptr<float>(0), sv.ptr<float>(0) + dim);
  m.w.push_back(static_cast<float>(-rho));
  // OpenCV's sign convention depends on the label order: make persons score higher.
  double pos = 0, neg = 0;
  int np = 0, nn = 0;
  for (const auto* s : train)
    (s->label > 0 ? (pos += m.score(s->hog), ++np) : (neg += m.score(s->hog), ++nn));
  if (np > 0 && nn > 0 && pos / np < neg / nn)
    for (auto& v : m.w) v = -v;
  return m;
}
}  // namespace

std::vector<float> personWindowHog(const cv::Mat& grey, const cv::Rect& window) {
  WF_ASSERT(grey.type() == CV_8UC1, "personWindowHog needs a CV_8U image");
  WF_ASSERT((window & cv::Rect(0, 0, grey.cols, grey.rows)) == window && window.area() > 0,
            "personWindowHog: window outside the image");
  cv::Mat win;
  cv::resize(grey(window), win, cv::Size(kPersonWinW, kPersonWinH), 0, 0, cv::INTER_AREA);
  std::vector<float> d;
  defaultHog().compute(win, d);
  return d;
}

LinearHogModel LinearHogModel::openCvDefault() {
  LinearHogModel m;
  m.w = cv::HOGDescriptor::getDefaultPeopleDetector();
  return m;
}

double LinearHogModel::score(const std::vector<float>& hog) const {
  WF_ASSERT(w.size() == hog.size() + 1, "LinearHogModel: descriptor size mismatch");
  double s = w.back();
  for (size_t i = 0; i < hog.size(); ++i) s += static_cast<double>(w[i]) * hog[i];
  return s;
}

void saveLinearHogModel(const LinearHogModel& model, const std::string& path) {
  cv::FileStorage fs;
  if (!fs.open(path, cv::FileStorage::WRITE)) throw IoError("cannot write " + path);
  fs << "hog_svm" << model.w;
}

LinearHogModel loadLinearHogModel(const std::string& path) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) throw IoError("cannot read " + path);
  } catch (const cv::Exception&) {
    throw InputError(path + ": not an OpenCV YAML/XML file");
  }
  LinearHogModel m;
  if (fs["hog_svm"].empty()) throw InputError(path + ": no 'hog_svm' entry");
  fs["hog_svm"] >> m.w;
  if (m.w.size() != hogSize() + 1)
    throw InputError(path + ": 'hog_svm' has " + std::to_string(m.w.size()) + " values, need " +
                     std::to_string(hogSize() + 1));
  return m;
}

std::string EerAsslParams::validate() const {
  if (bins < 1) return "bins must be >= 1";
  if (picks_per_bin < 2) return "picks_per_bin must be >= 2";
  if (!(holdout_fraction > 0 && holdout_fraction < 1)) return "holdout_fraction must be in (0, 1)";
  if (!(svm_c > 0)) return "svm_c must be > 0";
  if (!(min_gain >= 0)) return "min_gain must be >= 0";
  return {};
}

double balancedAccuracy(const LinearHogModel& model, const std::vector<PersonSample>& samples) {
  int tp = 0, p = 0, tn = 0, n = 0;
  for (const auto& s : samples) {
    const bool said = model.score(s.hog) > 0;
    if (s.label > 0)
      ++p, tp += said;
    else
      ++n, tn += !said;
  }
  if (p == 0 || n == 0) return 0.5;
  return 0.5 * (static_cast<double>(tp) / p + static_cast<double>(tn) / n);
}

AsslReport adaptPersonModel(const LinearHogModel& initial, const std::vector<PersonSample>& samples,
                            const EerAsslParams& params) {
  if (const auto e = params.validate(); !e.empty()) throw InputError("EER-ASSL: " + e);
  if (initial.w.size() != hogSize() + 1)
    throw InputError("EER-ASSL: initial model needs " + std::to_string(hogSize() + 1) + " values");
  for (const auto& s : samples)
    if (s.hog.size() != hogSize() || (s.label != 1 && s.label != -1))
      throw InputError("EER-ASSL: samples need a 3780-value HOG and a label of +1 or -1");
  AsslReport rep;
  rep.model = initial;
  if (samples.empty()) return rep;
  std::vector<const PersonSample*> order;
  for (const auto& s : samples) order.push_back(&s);
  std::stable_sort(order.begin(), order.end(), [](const PersonSample* a, const PersonSample* b) {
    return a->frame < b->frame;
  });
  const int f0 = order.front()->frame, f1 = order.back()->frame;
  const double span = static_cast<double>(f1 - f0 + 1) / params.bins;
  std::mt19937_64 rng(params.seed);
  std::vector<const PersonSample*> kept;  // training samples of the kept bins
  std::vector<PersonSample> held;         // every bin's held-back samples so far
  size_t next = 0;
  for (int b = 0; b < params.bins; ++b) {
    const int lo = f0 + static_cast<int>(std::floor(b * span));
    const int hi =
        b + 1 == params.bins ? f1 : f0 + static_cast<int>(std::floor((b + 1) * span)) - 1;
    std::vector<const PersonSample*> pos, neg;
    while (next < order.size() && order[next]->frame <= hi) {
      (order[next]->label > 0 ? pos : neg).push_back(order[next]);
      ++next;
    }
    AsslBinReport br;
    br.first_frame = lo;
    br.last_frame = hi;
    br.candidates = static_cast<int>(pos.size() + neg.size());
    // Stratified hold-out.
    std::vector<const PersonSample*> pool_pos, pool_neg;
    for (auto* list : {&pos, &neg}) {
      std::shuffle(list->begin(), list->end(), rng);
      const size_t nh = static_cast<size_t>(std::lround(list->size() * params.holdout_fraction));
      for (size_t i = 0; i < list->size(); ++i) {
        if (i < nh)
          held.push_back(*(*list)[i]);
        else
          (list == &pos ? pool_pos : pool_neg).push_back((*list)[i]);
      }
      br.held_back += static_cast<int>(nh);
    }
    br.score_before = balancedAccuracy(rep.model, held);
    br.score_after = br.score_before;
    const int half = params.picks_per_bin / 2;
    const auto ip = pickInformative(rep.model, pool_pos, kept, half);
    const auto in = pickInformative(rep.model, pool_neg, kept, half);
    br.picked_pos = static_cast<int>(ip.size());
    br.picked_neg = static_cast<int>(in.size());
    std::vector<const PersonSample*> train = kept;
    for (size_t i : ip) train.push_back(pool_pos[i]);
    for (size_t i : in) train.push_back(pool_neg[i]);
    const bool both_labels =
        std::any_of(train.begin(), train.end(), [](auto* s) { return s->label > 0; }) &&
        std::any_of(train.begin(), train.end(), [](auto* s) { return s->label < 0; });
    if (both_labels && (!ip.empty() || !in.empty())) {
      const LinearHogModel cand = trainLinearSvm(train, params.svm_c);
      br.score_after = balancedAccuracy(cand, held);
      if (br.score_after > br.score_before + params.min_gain) {
        br.kept = true;
        rep.model = cand;
        kept = std::move(train);
        ++rep.kept_bins;
      }
    }
    rep.bins.push_back(br);
  }
  rep.training_samples = static_cast<int>(kept.size());
  return rep;
}

double DetectionCounts::precision() const {
  return detections > 0 ? static_cast<double>(true_positives) / detections : std::nan("");
}
double DetectionCounts::recall() const {
  return people > 0 ? static_cast<double>(found) / people : std::nan("");
}
DetectionCounts& DetectionCounts::operator+=(const DetectionCounts& o) {
  detections += o.detections;
  true_positives += o.true_positives;
  people += o.people;
  found += o.found;
  return *this;
}

DetectionCounts scoreDetections(const std::vector<cv::Rect>& boxes, const cv::Mat& ids,
                                const DetectionEvalParams& p) {
  WF_ASSERT(ids.type() == CV_8UC1, "scoreDetections needs a CV_8U id mask");
  struct Person {
    int pixels = 0;
    int x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;
    bool matched = false;
  };
  std::vector<Person> people(256);
  for (int y = 0; y < ids.rows; ++y) {
    const uint8_t* r = ids.ptr<uint8_t>(y);
    for (int x = 0; x < ids.cols; ++x) {
      if (!r[x]) continue;
      Person& q = people[r[x]];
      ++q.pixels;
      q.x0 = std::min(q.x0, x), q.x1 = std::max(q.x1, x);
      q.y0 = std::min(q.y0, y), q.y1 = std::max(q.y1, y);
    }
  }
  auto countable = [&](const Person& q) {
    return q.pixels >= p.min_person_pixels && q.y1 - q.y0 + 1 >= p.min_person_height_px;
  };
  DetectionCounts c;
  for (int id = 1; id < 256; ++id) c.people += countable(people[id]);
  const cv::Rect image(0, 0, ids.cols, ids.rows);
  for (const auto& b0 : boxes) {
    const cv::Rect b = b0 & image;
    if (b.area() <= 0) {
      ++c.detections;
      continue;
    }
    std::vector<int> in_box(256, 0);
    for (int y = b.y; y < b.y + b.height; ++y) {
      const uint8_t* r = ids.ptr<uint8_t>(y);
      for (int x = b.x; x < b.x + b.width; ++x) ++in_box[r[x]];
    }
    int best = 0;
    double best_cover = 0;
    for (int id = 1; id < 256; ++id) {
      if (!in_box[id] || people[id].matched) continue;
      const double box_cover = static_cast<double>(in_box[id]) / b.area();
      const double person_cover = static_cast<double>(in_box[id]) / people[id].pixels;
      if (box_cover >= p.min_box_cover && person_cover >= p.min_person_cover &&
          box_cover > best_cover)
        best_cover = box_cover, best = id;
    }
    if (best > 0 && !countable(people[best])) continue;  // a small person: not scored
    ++c.detections;
    if (best > 0) {
      people[best].matched = true;
      ++c.true_positives;
      ++c.found;
    }
  }
  return c;
}

}  // namespace wayfinder::vision
