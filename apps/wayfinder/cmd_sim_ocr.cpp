// `wayfinder sim ocr`: the door-sign OCR bench. Random trials on a bundled building with the
// true pose (the walker's own viewpoints, people, sensor noise, motion blur); on every
// sign-reading frame the signs in view are known (sim/sign_truth.h), so the bench prints the
// signs passed within 2 m and read, the views read right / wrong by range and angle, the
// wrong numbers and the reader's CPU per frame. Registered under `sim` (cmd_sim.cpp runs
// first: the command list is in file-name order).
#include <CLI/CLI.hpp>
#include <array>
#include <cstdio>
#include <memory>
#include <string>
#include <wayfinder/core/error.h>
#include <wayfinder/core/progress.h>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/buildings.h>
#include <wayfinder/sim/trial.h>

namespace ws = wayfinder::sim;

namespace {

struct OcrArgs {
  std::string building = "corridor_repetitive", localize = "gt", views, ocr = "oblique";
  int people = 5, n = 5, sign_every = 2;
  uint64_t seed = 1;
  double min_m = 8, max_m = 30;
};

void run(const OcrArgs& a) {
  if (a.n < 1) throw wayfinder::InputError("--n must be >= 1");
  const auto plan = wayfinder::map::loadFloorPlan(ws::findBuilding(a.building));
  const auto ends = ws::randomTrialEnds(plan, a.n, a.seed, a.min_m, a.max_m);
  std::FILE* vf = nullptr;
  if (!a.views.empty()) {
    vf = std::fopen(a.views.c_str(), "w");
    if (!vf) throw wayfinder::IoError("cannot write '" + a.views + "'");
    std::fprintf(vf, "# trial frame text read range_m angle_deg width_px height_px\n");
  }
  // Views by range (m) and angle off the plate's normal (deg).
  const std::array<double, 6> rb = {1.0, 1.5, 2.0, 2.5, 3.0, 4.01};
  const std::array<double, 6> ab = {30, 45, 60, 70, 80, 90.01};
  int views[6][6] = {}, right[6][6] = {};
  int seen = 0, seen_read = 0, near = 0, near_read = 0;
  int passed = 0, read = 0, reads = 0, wrong = 0, v_all = 0, v_right = 0, v_wrong = 0, frames = 0;
  double ocr_cpu = 0;
  wayfinder::ProgressReporter progress("ocr trials", a.n);
  std::printf("%3s %-14s %-14s %6s %6s %6s %6s %6s %6s %8s  %s\n", "#", "from", "to", "frames",
              "views", "right", "wrongv", "reads", "wrong", "passed", "missed");
  for (int i = 0; i < a.n; ++i) {
    ws::TrialParams p;
    p.from = ends[i].from;
    p.to = ends[i].to;
    p.seed = a.seed + static_cast<uint64_t>(i);
    p.people = a.people;
    p.sign_every = a.sign_every;
    p.localize = a.localize;
    p.read_signs_gt = true;
    p.ocr = a.ocr;
    const ws::TrialResult r = ws::runTrial(plan, p);
    int tv = 0, tr = 0, tw = 0;
    for (const auto& v : r.sign_views) {
      size_t ri = 0, ai = 0;
      while (ri + 1 < rb.size() && v.range_m >= rb[ri]) ++ri;
      while (ai + 1 < ab.size() && v.angle_deg >= ab[ai]) ++ai;
      ++views[ri][ai];
      right[ri][ai] += v.read == v.text;
      ++tv;
      tr += v.read == v.text;
      tw += !v.read.empty() && v.read != v.text;
      if (vf)
        std::fprintf(vf, "%d %d %s %s %.2f %.1f %.1f %.1f\n", i, v.frame, v.text.c_str(),
                     v.read.empty() ? "-" : v.read.c_str(), v.range_m, v.angle_deg, v.width_px,
                     v.height_px);
    }
    std::string missed;
    for (const auto& s : r.sign_log)
      if (s.find("missed") != std::string::npos) missed += (missed.empty() ? "" : ", ") + s;
    std::printf("%3d %-14s %-14s %6d %6d %6d %6d %6d %6d %5d/%-3d %s\n", i, r.from.c_str(),
                r.to.c_str(), r.ocr_frames, tv, tr, tw, r.ocr_reads, r.ocr_wrong, r.signs_read,
                r.signs_passed, missed.c_str());
    std::fflush(stdout);
    passed += r.signs_passed;
    read += r.signs_read;
    seen += r.signs_in_view;
    seen_read += r.signs_read_in_view;
    near += r.signs_in_view_near;
    near_read += r.signs_read_in_view_near;
    reads += r.ocr_reads;
    wrong += r.ocr_wrong;
    v_all += tv;
    v_right += tr;
    v_wrong += tw;
    frames += r.ocr_frames;
    ocr_cpu += r.ocr_cpu_s;
    progress.update(i + 1);
  }
  progress.finish();
  if (vf) std::fclose(vf);
  std::printf(
      "\nnumber-sign views read right, by range (rows, m) and angle off the plate's "
      "normal (columns, deg):\n%-10s",
      "range");
  const char* an[] = {"<30", "30-45", "45-60", "60-70", "70-80", "80-90"};
  const char* rn[] = {"<1", "1-1.5", "1.5-2", "2-2.5", "2.5-3", "3-4"};
  for (const char* s : an) std::printf(" %9s", s);
  std::printf("\n");
  for (int ri = 0; ri < 6; ++ri) {
    std::printf("%-10s", rn[ri]);
    for (int ai = 0; ai < 6; ++ai) {
      char c[24];
      std::snprintf(c, sizeof(c), "%d/%d", right[ri][ai], views[ri][ai]);
      std::printf(" %9s", views[ri][ai] ? c : "-");
    }
    std::printf("\n");
  }
  std::printf(
      "%s, %d people, seed %llu, %d trials (localize %s, ocr %s, signs read every %d frames): "
      "number "
      "signs passed within 2 m read: %d of %d (%.0f %%); views within 4 m read right %d of %d "
      "(%.0f %%), wrong text on a sign's plate %d; readings %d, wrong (no such sign within "
      "4 m) %d; reader CPU %.1f ms per frame over %d frames\n",
      plan.name().c_str(), a.people, static_cast<unsigned long long>(a.seed), a.n,
      a.localize.c_str(), a.ocr.c_str(), a.sign_every, read, passed,
      passed ? 100.0 * read / passed : 0.0, v_right, v_all, v_all ? 100.0 * v_right / v_all : 0.0,
      v_wrong, reads, wrong, frames ? 1000.0 * ocr_cpu / frames : 0.0, frames);
  // What a forward camera could read at all: the passed signs some reading frame saw.
  std::printf(
      "of the %d signs passed within 2 m: %d were in view of a reading frame within 4 m, %d "
      "of them read (%.0f %%); %d within 2.5 m, %d of them read (%.0f %%); %d never in view "
      "within 4 m\n",
      passed, seen, seen_read, seen ? 100.0 * seen_read / seen : 0.0, near, near_read,
      near ? 100.0 * near_read / near : 0.0, passed - seen);
}

}  // namespace

void addCommand_sim_ocr(CLI::App& app) {
  CLI::App* sim = nullptr;
  try {
    sim = app.get_subcommand("sim");
  } catch (const CLI::OptionNotFound&) {
  }
  if (!sim) return;
  auto a = std::make_shared<OcrArgs>();
  auto* c = sim->add_subcommand(
      "ocr", "Door-sign OCR bench: signs passed and read along random trials' walker views");
  c->add_option("--building", a->building, "office | library | station | corridor_repetitive")
      ->capture_default_str();
  c->add_option("--n", a->n, "number of trials")->capture_default_str();
  c->add_option("--seed", a->seed, "seed (trial i uses seed + i)")->capture_default_str();
  c->add_option("--people", a->people, "people walking on the floor")->capture_default_str();
  c->add_option("--sign-every", a->sign_every, "read door signs on every Nth frame")
      ->capture_default_str();
  c->add_option("--localize", a->localize, "gt (true pose, no SLAM: fast) or slam")
      ->capture_default_str();
  c->add_option("--ocr", a->ocr, "oblique (DoorSignParams::oblique + votes) or plate (earlier)")
      ->capture_default_str();
  c->add_option("--min-m", a->min_m, "shortest route length, m")->capture_default_str();
  c->add_option("--max-m", a->max_m, "longest route length, m")->capture_default_str();
  c->add_option("--views", a->views, "write every sign view (frame, text, read, range, angle)");
  c->callback([a] { run(*a); });
}
