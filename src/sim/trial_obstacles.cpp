#include <wayfinder/sim/trial_obstacles.h>

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <wayfinder/core/error.h>
#include <wayfinder/core/time.h>

namespace wayfinder::sim {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// Stop / veer / go ahead (our planner cues; warnings are the pipeline's texts).
bool isPlannerCue(const std::string& text) {
  return text == "Stop." || text.rfind("Veer ", 0) == 0 || text.rfind("Keep ", 0) == 0 ||
         text == "Go ahead.";
}

bool isStepWarning(const std::string& text) { return text.rfind("Step ", 0) == 0; }

double wrap(double a) { return std::atan2(std::sin(a), std::cos(a)); }

const TrialObstacleParams& checked(const TrialObstacleParams& p) {
  if (auto e = p.validate(); !e.empty()) throw InputError("TrialObstacleParams: " + e);
  return p;
}

nav::ObstacleParams pipelineParams(const TrialObstacleParams& p) {
  nav::ObstacleParams o = p.pipeline;
  // The chest camera is worn at a known height (the user's calibration): the floor the
  // walker stands on is that far below it (up close to a sofa, a fresh fit took the seat).
  if (p.floor_height_prior) o.ground.camera_height_m = p.eye_height_m;
  o.planner.user_radius_m = p.plan_clearance_m;
  o.planner.blind_range_m = p.plan_blind_m;
  o.planner.scan_first = p.plan_scan_first;
  o.planner.unknown_is_free = p.plan_unknown_free;
  o.planner.scan_max_deg = p.plan_scan_max_deg;
  o.planner.steps_block = p.plan_steps_block;
  o.planner.scan_keep_clearance = p.plan_keep_clearance;
  o.planner.scan_lanes = p.plan_lanes;
  o.planner.lane_lead_m = p.lane_lead_m;
  o.memory_s = p.plan_memory_s;
  return o;
}

}  // namespace

std::string TrialObstacleParams::validate() const {
  if (!(eye_height_m > 0.3 && eye_height_m < 2.5)) return "eye_height_m must be in (0.3, 2.5)";
  if (!(body_radius_m > 0) || !(step_min_m > 0)) return "body_radius_m, step_min_m must be > 0";
  if (!(plan_clearance_m >= 0) || !(plan_blind_m >= 0) || !(plan_memory_s >= 0))
    return "plan_clearance_m, plan_blind_m and plan_memory_s must be >= 0";
  if (!(goal_ahead_m > 0) || !(stop_ahead_m > 0) || !(stop_half_width_m > 0))
    return "goal_ahead_m, stop_ahead_m, stop_half_width_m must be > 0";
  if (veer_min_deg < 0 || veer_slight_below_deg < 0 || veer_blocked_deg < 0 || veer_repeat_s < 0 ||
      cue_gap_s < 0 || stop_wait_s < 0 || message_stale_s < 0 || !(moving_window_s > 0) ||
      moving_min_m < 0)
    return "veer_min_deg and the times must be >= 0";
  if (cue_frames < 1) return "cue_frames must be >= 1";
  if (!(lane_lead_m >= 0) || !(keep_hold_s >= 0)) return "lane_lead_m, keep_hold_s must be >= 0";
  if (step_min_hits < 1 || !(veer_max_turn_rate_deg_s > 0) || !(veer_max_goal_deg > 0))
    return "step_min_hits must be >= 1, veer_max_turn_rate_deg_s and veer_max_goal_deg > 0";
  if (!(veer_quiet_goal_m >= 0) || !(veer_none_goal_m >= 0))
    return "veer_quiet_goal_m and veer_none_goal_m must be >= 0";
  if (!(step_memory_s >= 0) || !(step_remind_m >= 0) || !(step_corridor_m >= 0) ||
      !(step_retell_m >= 0))
    return "step_memory_s, step_remind_m, step_corridor_m, step_retell_m must be >= 0";
  if (auto e = pipeline.validate(); !e.empty()) return "pipeline: " + e;
  return {};
}

double routeGoalBearingDeg(const nav::Route& route, double progress_m, const nav::PlanPose& pose,
                           double ahead_m) {
  const auto proj = route.project(pose, progress_m - 2.0);
  const double s = (proj ? proj->s : progress_m) + ahead_m;
  const Eigen::Vector2d d = route.pointAt(std::min(s, route.length())) - pose.p;
  if (d.norm() < 1e-6) return 0.0;
  return -wrap(std::atan2(d.y(), d.x()) - pose.yaw) / kDeg;
}

ObstacleCues::ObstacleCues(const TrialObstacleParams& params)
    : p_(checked(params)),
      pipe_(pipelineParams(params)),
      debug_(std::getenv("WF_TRIAL_DEBUG") != nullptr) {}

void ObstacleCues::queue(Msg m) {
  // One planner cue (stop / veer / go ahead) at a time, the newest; one step warning, the
  // newest; one warning per text.
  auto cue = [](const Msg& x) { return isPlannerCue(x.text); };
  auto step = [](const Msg& x) { return isStepWarning(x.text); };
  for (auto it = queue_.begin(); it != queue_.end();)
    if ((cue(m) && cue(*it)) || (step(m) && step(*it)) || it->text == m.text)
      it = queue_.erase(it);
    else
      ++it;
  queue_.push_back(std::move(m));
}

void ObstacleCues::rememberSteps(TimeNs t, const nav::ObstacleFrame& f, const SE3& T_world_cam,
                                 std::optional<double> goal_distance_m) {
  const Eigen::Vector2d here = T_world_cam.translation().head<2>();
  if (last_p_) path_m_ += (here - *last_p_).norm();
  last_p_ = here;
  if (p_.step_memory_s <= 0) return;
  // This frame's step edges, in the plan frame (one point per 0.1 m cell, the newest kind).
  if (f.floor.valid)
    for (const auto& h : f.hazards) {
      const bool down = h.kind == nav::HazardKind::kStepDown;
      if (!down && h.kind != nav::HazardKind::kStepUp) continue;
      for (const auto& q : h.points) {
        const Eigen::Vector2d w =
            (T_world_cam * f.floor.toCamera(Eigen::Vector3d(q.x(), q.y(), 0.0))).head<2>();
        auto cell = [](const Eigen::Vector2d& a) {
          return Eigen::Vector2i(static_cast<int>(std::floor(a.x() / 0.1)),
                                 static_cast<int>(std::floor(a.y() / 0.1)));
        };
        auto it = std::find_if(steps_.begin(), steps_.end(),
                               [&](const StepPoint& s) { return cell(s.p) == cell(w); });
        if (it == steps_.end())
          steps_.push_back({w, t, down, 1});
        else if (it->t_ns != t)
          *it = {w, t, down, it->hits + 1};
      }
    }
  const TimeNs keep = secondsToNs(p_.step_memory_s);
  steps_.erase(std::remove_if(steps_.begin(), steps_.end(),
                              [&](const StepPoint& s) { return t - s.t_ns > keep; }),
               steps_.end());
  // The nearest known step ahead of the body (its heading: standing, there is no walking
  // direction), and whether it is a step down (most of its points within 0.5 m say).
  Eigen::Vector2d fwd = T_world_cam.rotationMatrix().col(2).head<2>();
  if (fwd.norm() < 1e-6) return;
  fwd.normalize();
  const Eigen::Vector2d left(-fwd.y(), fwd.x());
  const StepPoint* nearest = nullptr;
  double best = p_.step_remind_m;
  for (const auto& s : steps_) {
    const Eigen::Vector2d r = s.p - here;
    const double along = r.dot(fwd), lateral = r.dot(left);
    if (s.hits >= p_.step_min_hits && along > -0.1 && along < best &&
        std::abs(lateral) < p_.step_corridor_m) {
      best = along;
      nearest = &s;
    }
  }
  if (debug_)
    std::fprintf(
        stderr, "  steps known %zu, nearest ahead %s\n", steps_.size(),
        nearest ? (std::to_string(nearest->p.x()) + "," + std::to_string(nearest->p.y())).c_str()
                : "-");
  if (!nearest) return;
  const double distance = (nearest->p - here).norm();
  if (goal_distance_m && p_.beyond_goal_m >= 0 && distance > *goal_distance_m + p_.beyond_goal_m)
    return;
  if (step_told_at_m_ && path_m_ - *step_told_at_m_ < p_.step_retell_m) return;
  int down = 0, up = 0;
  for (const auto& s : steps_)
    if (s.hits >= p_.step_min_hits && (s.p - nearest->p).norm() < 0.5) (s.down ? down : up)++;
  const Eigen::Vector2d r = nearest->p - here;
  const double bearing_deg = std::atan2(-r.dot(left), r.dot(fwd)) / kDeg;  // + = right
  Msg m;
  m.text = std::string(down >= up ? "Step down " : "Step up ") + nav::directionPhrase(bearing_deg) +
           ", " + nav::distancePhrase(distance);
  m.rank = 4;  // above the step warnings it stands for, with the way on; below "Stop"
  m.bearing_rad = -bearing_deg * kDeg;
  m.distance_m = distance;
  m.t_ns = t;
  if (debug_) std::fprintf(stderr, "  step reminder %s\n", m.text.c_str());
  queue(std::move(m));
}

void ObstacleCues::frame(TimeNs t, const cv::Mat& depth_m, const PinholeCamera& camera,
                         const SE3& T_world_cam, double goal_bearing_deg,
                         nav::InstructionEngine& engine, std::optional<double> goal_distance_m) {
  const double cpu0 = threadCpuSeconds();
  ++frames_;
  const nav::ObstacleFrame f =
      pipe_.process(t, depth_m, camera, {}, goal_bearing_deg, std::nullopt, T_world_cam);
  // Beyond the destination: the user stops before it (the end wall behind it).
  auto beyond_goal = [&](double distance_m) {
    return goal_distance_m && p_.beyond_goal_m >= 0 &&
           distance_m > *goal_distance_m + p_.beyond_goal_m;
  };
  for (const auto& w : f.warnings) {
    if (debug_) std::fprintf(stderr, "  warning %s (%.2f m)\n", w.text.c_str(), w.distance_m);
    if (beyond_goal(w.distance_m)) continue;
    Msg m;
    m.text = w.text;
    const bool step = w.kind == nav::HazardKind::kStepDown || w.kind == nav::HazardKind::kStepUp;
    m.rank = step ? 3 : 1;
    m.bearing_rad = -w.bearing_deg * kDeg;
    m.distance_m = w.distance_m;
    m.t_ns = t;
    queue(std::move(m));
  }
  rememberSteps(t, f, T_world_cam, goal_distance_m);
  // Is the walker moving (by the pose the system believes)? Cues are for a walker on its way.
  const Eigen::Vector3d p_now = T_world_cam.translation();
  track_.emplace_back(t, p_now);
  while (track_.size() > 2 && nsToSeconds(t - track_[1].first) >= p_.moving_window_s)
    track_.pop_front();
  const bool moving = nsToSeconds(t - track_.front().first) >= 0.5 * p_.moving_window_s &&
                      (p_now - track_.front().second).head<2>().norm() >= p_.moving_min_m;
  // Turning (a route turn under way) or the route far to one side: no veer cue (below).
  {
    const Eigen::Vector3d fwd = T_world_cam.rotationMatrix().col(2);
    yaws_.emplace_back(t, std::atan2(fwd.y(), fwd.x()));
    while (yaws_.size() > 2 && nsToSeconds(t - yaws_[1].first) >= 0.5) yaws_.pop_front();
  }
  const double turn_dt = nsToSeconds(t - yaws_.front().first);
  const bool turning =
      turn_dt > 0 && std::abs(wrap(yaws_.back().second - yaws_.front().second)) / turn_dt >
                         p_.veer_max_turn_rate_deg_s * kDeg;
  const bool near_goal = goal_distance_m && *goal_distance_m < p_.veer_quiet_goal_m;
  const bool no_veer = turning || std::abs(goal_bearing_deg) > p_.veer_max_goal_deg ||
                       (near_goal && f.plan.straight_free) ||
                       (goal_distance_m && *goal_distance_m < p_.veer_none_goal_m);
  const bool plan_ok = f.floor.valid && f.plan.found;
  const double since = nsToSeconds(t - said_t_);
  nav::LocalCue cue = nav::LocalCue::kStraight;
  if (f.floor.valid) {
    // Something right ahead of the body (an obstacle or person; a step edge only when steps
    // block the planner: otherwise it is crossed with care)?
    bool blocked_near = false;
    for (const auto& h : f.hazards) {
      const bool step = h.kind == nav::HazardKind::kStepDown || h.kind == nav::HazardKind::kStepUp;
      if (step && !p_.plan_steps_block) continue;
      for (const auto& q : h.points)
        if (q.y() > 0 && q.y() < p_.stop_ahead_m && std::abs(q.x()) < p_.stop_half_width_m &&
            !beyond_goal(q.norm()))
          blocked_near = true;
    }
    if (!f.plan.found) {
      cue = blocked_near ? nav::LocalCue::kStop : nav::LocalCue::kStraight;
    } else if (f.plan.lane_shift_m) {
      cue = f.plan.cue;  // straight on, or keep left / right to a free lane
    } else if ((std::abs(f.plan.heading_deg) >= p_.veer_min_deg &&
                (p_.veer_back_to_route || !f.plan.straight_free)) ||
               (!f.plan.straight_free && std::abs(f.plan.heading_deg) >= p_.veer_blocked_deg)) {
      // Beyond veer_min_deg, or any turn when straight on is not free (a pillar the route
      // line passes too close to): a small one is said as "slightly" (veer lambda).
      cue = f.plan.heading_deg > 0 ? nav::LocalCue::kVeerRight : nav::LocalCue::kVeerLeft;
    }
  }
  if (debug_)
    std::fprintf(
        stderr,
        "obst t %.1f floor %d h %.2f found %d heading %.0f goal %.0f subgoal %s frontiers %zu "
        "hazards %zu cue %s moving %d at %.2f %.2f mem %zu straight %d lane %.2f\n",
        nsToSeconds(t), f.floor.valid, f.floor.camera_height_m, f.plan.found, f.plan.heading_deg,
        goal_bearing_deg,
        f.plan.subgoal ? (std::to_string(f.plan.subgoal->x()).substr(0, 5) + "," +
                          std::to_string(f.plan.subgoal->y()).substr(0, 5))
                             .c_str()
                       : "-",
        f.plan.frontiers.size(), f.hazards.size(), nav::localCueName(cue), moving, p_now.x(),
        p_now.y(), f.remembered.size(), f.plan.straight_free, f.plan.lane_shift_m.value_or(9.0));
  if (debug_)
    for (const auto& h : f.hazards) {
      Eigen::Vector2d nearest(0, 1e9);
      for (const auto& q : h.points)
        if (q.norm() < nearest.norm()) nearest = q;
      std::fprintf(stderr, "  hazard %s %.2f m %.0f deg, nearest point x %.2f y %.2f, %zu points\n",
                   nav::hazardKindName(h.kind), h.distance_m, h.bearing_deg, nearest.x(),
                   nearest.y(), h.points.size());
    }
  run_ = cue == run_cue_ ? run_ + 1 : 1;
  run_cue_ = cue;
  Msg m;
  m.t_ns = t;
  m.rank = 2;
  // Edging over after "Keep left/right": until the walker faces the way it went before
  // (it turns out, walks over and turns back: its heading is not the lane's meanwhile),
  // at least past its reaction, at most keep_hold_s.
  const Eigen::Vector3d fwd = T_world_cam.rotationMatrix().col(2);
  const double yaw_now = std::atan2(fwd.y(), fwd.x());
  const bool keeping =
      (said_cue_ == nav::LocalCue::kKeepLeft || said_cue_ == nav::LocalCue::kKeepRight) &&
      since < p_.keep_hold_s && (since < 1.8 || std::abs(wrap(yaw_now - keep_yaw_)) > 10.0 * kDeg);
  auto keep = [&](bool right) {
    m.text = right ? "Keep right." : "Keep left.";
    m.haptic = right ? nav::HapticCode::kRight : nav::HapticCode::kLeft;
    m.bearing_rad = (right ? -1.0 : 1.0) * p_.pipeline.planner.lane_angle_deg * kDeg;
    m.interrupt = true;  // it is planned for ~1 s from now: it cannot wait for a remark
    said_cue_ = right ? nav::LocalCue::kKeepRight : nav::LocalCue::kKeepLeft;
    keep_yaw_ = yaw_now;
  };
  auto veer = [&](bool right, double bearing_rad) {
    // Sized to the planned heading: a small one is "slightly" (the walker turns about half)
    // when straight on is free (a drift back toward the route); getting round something
    // in the way keeps the full veer (a slight one left the narrow-cane walker's body on a
    // pillar's edge).
    const bool slight =
        std::abs(bearing_rad) < p_.veer_slight_below_deg * kDeg && plan_ok && f.plan.straight_free;
    m.text = std::string(slight ? "Veer slightly " : "Veer ") + (right ? "right." : "left.");
    m.haptic = right ? nav::HapticCode::kRight : nav::HapticCode::kLeft;
    m.bearing_rad = bearing_rad;
    m.interrupt = true;  // a turn away from something cannot wait for a remark to end
    said_cue_ = right ? nav::LocalCue::kVeerRight : nav::LocalCue::kVeerLeft;
  };
  if (stopped_) {
    // After "Stop": once the walker has had time to stop, a way on: straight on if the way
    // ahead is free, the planned side if there is a plan, else toward the route (then the
    // other side, in turns: the camera may not see the gap from where the walker stands).
    if (since >= p_.stop_wait_s) {
      if (plan_ok && std::abs(f.plan.heading_deg) < p_.veer_min_deg &&
          (f.plan.straight_free || std::abs(f.plan.heading_deg) < p_.veer_blocked_deg)) {
        m.text = "Go ahead.";
        m.haptic = nav::HapticCode::kStraight;
        said_cue_ = nav::LocalCue::kStraight;
      } else if (plan_ok && f.plan.lane_shift_m) {
        keep(*f.plan.lane_shift_m > 0);
      } else if (plan_ok) {
        veer(f.plan.heading_deg > 0, -f.plan.heading_deg * kDeg);
      } else {
        // No way found: toward the route when it lies to one side (the route keeps clear of
        // the plan's obstacles; the other side, tried in turns, led walkers behind the sofa
        // to its far corner); else away from the nearest thing (not into a pillar beside the
        // walker), else toward the route, then the other side, in turns.
        const auto& nb = f.plan.nearest_blocked;
        const bool route_aside =
            p_.blind_route_side_deg >= 0 && std::abs(goal_bearing_deg) >= p_.blind_route_side_deg;
        const bool right = route_aside ? goal_bearing_deg > 0
                           : p_.stop_away_from_nearest && nb && nb->norm() < p_.stop_ahead_m &&
                                   std::abs(nb->x()) > 0.05
                               ? (nb->x() < 0) != (blocked_tries_ % 2 == 1)
                               : (goal_bearing_deg > 0) != (blocked_tries_ % 2 == 1);
        veer(right, (right ? -30.0 : 30.0) * kDeg);
        ++blocked_tries_;
      }
      // The way on ranks with "Stop" (above step warnings, which repeat while the walker
      // stands at a step: a "Go ahead" outranked by them went stale and the walker stood
      // for good); the stop is over only once it has been said (released()), until then it
      // is offered again every stop_wait_s.
      m.rank = 4;
      said_t_ = t;
      queue(std::move(m));
    }
  } else if (moving && run_ >= p_.cue_frames) {
    if (cue == nav::LocalCue::kStop) {
      m.text = "Stop.";
      m.rank = 5;
      m.interrupt = true;
      m.haptic = nav::HapticCode::kStop;
      stopped_ = true;
      said_cue_ = cue;
      said_t_ = t;
      queue(std::move(m));
    } else if (keeping) {
      // edging over to the lane asked for: its heading is not the lane's yet
    } else if (cue == nav::LocalCue::kKeepLeft || cue == nav::LocalCue::kKeepRight) {
      if (since >= p_.cue_gap_s) {
        keep(cue == nav::LocalCue::kKeepRight);
        said_t_ = t;
        queue(std::move(m));
      }
    } else if (cue != nav::LocalCue::kStraight && !no_veer &&
               (since >= p_.veer_repeat_s || (cue != said_cue_ && since >= p_.cue_gap_s))) {
      veer(cue == nav::LocalCue::kVeerRight, -f.plan.heading_deg * kDeg);
      said_t_ = t;
      queue(std::move(m));
    }
    if (cue == nav::LocalCue::kStraight) blocked_tries_ = 0;
  }
  // Stale messages go; the most urgent queued one is pushed when nothing of ours is waiting
  // in the engine, or when it outranks what is.
  queue_.erase(
      std::remove_if(queue_.begin(), queue_.end(),
                     [&](const Msg& m) { return nsToSeconds(t - m.t_ns) > p_.message_stale_s; }),
      queue_.end());
  if (awaiting_ && nsToSeconds(t - awaiting_->t_ns) > 2 * p_.message_stale_s + 1.0)
    awaiting_.reset();  // dropped by the engine
  if (!queue_.empty()) {
    auto best = std::max_element(queue_.begin(), queue_.end(),
                                 [](const Msg& a, const Msg& b) { return a.rank < b.rank; });
    // A step warning waiting in the engine for over a second is pushed again with the
    // distance of now (the engine may have dropped it: cut off by a "Stop" or the user).
    const bool step_again = awaiting_ && isStepWarning(best->text) &&
                            isStepWarning(awaiting_->text) &&
                            nsToSeconds(t - awaiting_->t_ns) >= 1.0;
    if (!awaiting_ || best->rank > awaiting_->rank || step_again) {
      if (debug_) std::fprintf(stderr, "  push %s (rank %d)\n", best->text.c_str(), best->rank);
      engine.pushHazard(best->text, t, best->bearing_rad, best->distance_m, best->haptic,
                        best->interrupt);
      awaiting_ = *best;
      awaiting_->t_ns = t;
      queue_.erase(best);
    }
  }
  cpu_s_ += threadCpuSeconds() - cpu0;
}

void ObstacleCues::released(const nav::GuidanceEvent& e) {
  if (e.kind != nav::EventKind::kHazard) return;
  const bool cue = isPlannerCue(e.text);
  if (cue) said_t_ = std::max(said_t_, e.t_ns);    // cue gaps count from when it is said
  if (cue && e.text != "Stop.") stopped_ = false;  // the way on after a stop was said
  if (isStepWarning(e.text)) step_told_at_m_ = path_m_;
  if (awaiting_ && awaiting_->text == e.text) {
    (cue ? cues_said_ : warnings_said_)++;
    awaiting_.reset();
  }
}

CollisionMonitor::CollisionMonitor(const map::FloorPlan& plan, int floor, double body_radius_m,
                                   double step_min_m)
    : plan_(plan), floor_(floor), r_(body_radius_m), step_min_(step_min_m) {
  if (floor < 0 || floor >= static_cast<int>(plan.floors().size()))
    throw InputError("CollisionMonitor: no floor index " + std::to_string(floor));
  touching_.assign(plan.floors()[floor].obstacles.size(), 0);
}

void CollisionMonitor::update(double t_s, const Eigen::Vector2d& p, bool careful) {
  const auto& obs = plan_.floors()[floor_].obstacles;
  char line[160];
  for (size_t i = 0; i < obs.size(); ++i) {
    const auto& poly = obs[i].footprint;
    double d = map::pointInPolygon(p, poly) ? 0.0 : 1e9;
    for (size_t k = 0; k < poly.size() && d > 0; ++k)
      d = std::min(d, map::pointSegmentDistance(p, poly[k], poly[(k + 1) % poly.size()]));
    if (d < r_ && !touching_[i]) {
      touching_[i] = 1;
      ++body_;
      std::snprintf(line, sizeof(line), "t %.1f s: body touched %s (centre %.2f m from it)", t_s,
                    obs[i].id.c_str(), d);
      log_.push_back(line);
    } else if (d > r_ + 0.5) {
      touching_[i] = 0;
    }
  }
  const double level = plan_.floorOffsetAt(floor_, p);
  if (level_ && std::abs(level - *level_) >= step_min_ && !careful) {
    ++falls_;
    std::snprintf(line, sizeof(line), "t %.1f s: stepped %s %.2f m unwarned", t_s,
                  level < *level_ ? "down" : "up", std::abs(level - *level_));
    log_.push_back(line);
  }
  level_ = level;
}

}  // namespace wayfinder::sim
