#include <wayfinder/nav/route_planner.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <numbers>
#include <queue>
#include <set>
#include <wayfinder/core/error.h>

namespace wayfinder::nav {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return {};
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

bool stripPrefix(std::string* s, const std::string& prefix) {
  if (s->rfind(prefix, 0) != 0) return false;
  *s = trim(s->substr(prefix.size()));
  return true;
}

// Words users say for each kind of place.
std::optional<map::DestinationKind> kindFromWord(const std::string& w) {
  using K = map::DestinationKind;
  static const std::vector<std::pair<std::string, K>> words = {
      {"toilet", K::Toilet},          {"toilets", K::Toilet},     {"restroom", K::Toilet},
      {"restrooms", K::Toilet},       {"wc", K::Toilet},          {"bathroom", K::Toilet},
      {"elevator", K::Elevator},      {"lift", K::Elevator},      {"stairs", K::Stairs},
      {"staircase", K::Stairs},       {"exit", K::Exit},          {"way out", K::Exit},
      {"entrance", K::Entrance},      {"help desk", K::HelpDesk}, {"information", K::HelpDesk},
      {"ticket gate", K::TicketGate}, {"gate", K::TicketGate},    {"ticket gates", K::TicketGate}};
  for (const auto& [word, kind] : words)
    if (w == word) return kind;
  return std::nullopt;
}

}  // namespace

std::string RoutePlannerParams::validate() const {
  if (!(max_entry_m > 0)) return "max_entry_m must be > 0";
  if (entry_candidates < 1) return "entry_candidates must be >= 1";
  if (!(stairs_extra_m >= 0)) return "stairs_extra_m must be >= 0";
  if (!(landmark_corridor_m >= 0)) return "landmark_corridor_m must be >= 0";
  if (!(clearance_m >= 0) || !(clearance_min_m >= 0) ||
      (clearance_m > 0 && clearance_min_m > clearance_m))
    return "need 0 <= clearance_min_m <= clearance_m (or clearance_m = 0: off)";
  if (!(clearance_band_m > 0)) return "clearance_band_m must be > 0";
  if (!(clearance_bend_deg > 0 && clearance_bend_deg < 90))
    return "clearance_bend_deg must be in (0, 90)";
  return {};
}

RoutePlanner::RoutePlanner(const map::FloorPlan& plan, const RoutePlannerParams& params)
    : plan_(plan), p_(params) {
  if (auto e = p_.validate(); !e.empty()) throw InputError("route planner params: " + e);
}

std::vector<const map::Destination*> RoutePlanner::resolve(const std::string& query) const {
  std::string q = lower(trim(query));
  if (q.empty()) return {};
  if (const auto* d = plan_.findDestination(q)) return {d};
  stripPrefix(&q, "the ");
  const bool nearest = stripPrefix(&q, "nearest ") || stripPrefix(&q, "closest ");
  stripPrefix(&q, "the ");
  if (const auto* d = plan_.findDestination(q); d && !nearest) return {d};
  std::string number = q;
  if (stripPrefix(&number, "room ") || stripPrefix(&number, "number ") ||
      stripPrefix(&number, "office "))
    if (const auto* d = plan_.findDestination(number)) return {d};
  if (auto kind = kindFromWord(q)) {
    auto all = plan_.destinationsOfKind(*kind);
    if (!all.empty()) return all;
  }
  return {};
}

std::vector<int> RoutePlanner::search(const PlanPose& from, int goal, double* cost) const {
  const auto& nodes = plan_.nodes();
  const auto& edges = plan_.edges();
  const int n = static_cast<int>(nodes.size());
  const int start = n;  // virtual node at the pose
  *cost = kInf;
  if (goal < 0 || goal >= n) return {};

  // Entry edges: nearest nodes in sight on the pose's floor; the nearest node as fallback.
  std::vector<std::pair<double, int>> entry;
  for (int i = 0; i < n; ++i) {
    if (nodes[i].floor != from.floor) continue;
    const double d = (nodes[i].position - from.p).norm();
    if (d <= p_.max_entry_m && plan_.lineOfSight(from.floor, from.p, nodes[i].position))
      entry.push_back({d, i});
  }
  std::sort(entry.begin(), entry.end());
  if (entry.size() > static_cast<size_t>(p_.entry_candidates)) entry.resize(p_.entry_candidates);
  if (entry.empty()) {
    const int nn = plan_.nearestNode(from.floor, from.p);
    if (nn < 0) return {};
    entry.push_back({(nodes[nn].position - from.p).norm(), nn});
  }

  const auto& goal_p = nodes[goal].position;
  auto h = [&](int i) {
    const Eigen::Vector2d& p = i == start ? from.p : nodes[i].position;
    return (p - goal_p).norm();  // admissible: links cost >= 0, floors add no planar length
  };
  std::vector<double> g(n + 1, kInf);
  std::vector<int> parent(n + 1, -1);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  g[start] = 0;
  open.push({h(start), start});
  while (!open.empty()) {
    const auto [f, u] = open.top();
    open.pop();
    if (u == goal) break;
    if (f > g[u] + h(u) + 1e-9) continue;  // outdated entry
    auto relax = [&](int v, double w) {
      if (g[u] + w < g[v]) {
        g[v] = g[u] + w;
        parent[v] = u;
        open.push({g[v] + h(v), v});
      }
    };
    if (u == start) {
      for (const auto& [d, v] : entry) relax(v, d);
      continue;
    }
    for (int ei : plan_.incidentEdges(u)) {
      const map::GraphEdge& e = edges[ei];
      if (e.kind == map::EdgeKind::Stairs && p_.avoid_stairs) continue;
      const double w = e.length_m + (e.kind == map::EdgeKind::Stairs ? p_.stairs_extra_m : 0.0);
      relax(plan_.otherEnd(ei, u), w);
    }
  }
  if (!std::isfinite(g[goal])) return {};
  *cost = g[goal];
  std::vector<int> path;
  for (int v = goal; v != start; v = parent[v]) path.push_back(v);
  std::reverse(path.begin(), path.end());
  return path;
}

double RoutePlanner::cost(const PlanPose& from, const map::Destination& dest) const {
  double c = kInf;
  search(from, dest.node, &c);
  return c;
}

Route RoutePlanner::plan(const PlanPose& from, const std::string& query) const {
  const auto candidates = resolve(query);
  if (candidates.empty()) throw InputError("unknown destination '" + query + "'");
  const map::Destination* best = nullptr;
  double best_cost = kInf;
  for (const auto* d : candidates) {
    const double c = cost(from, *d);
    if (c < best_cost) {
      best_cost = c;
      best = d;
    }
  }
  if (!best) throw InputError("no route to '" + query + "' from here");
  return planTo(from, *best);
}

Route RoutePlanner::planTo(const PlanPose& from, const map::Destination& dest) const {
  double c = kInf;
  const auto path = search(from, dest.node, &c);
  if (path.empty()) throw InputError("no route to '" + dest.name + "' from here");
  return buildRoute(from, path, dest);
}

Route RoutePlanner::buildRoute(const PlanPose& from, const std::vector<int>& path,
                               const map::Destination& dest) const {
  const auto& nodes = plan_.nodes();
  Route r;
  r.destination_name = dest.name;
  for (const auto& f : plan_.floors()) r.floor_labels.push_back(f.id);
  RouteWaypoint w0;
  w0.p = from.p;
  w0.floor = from.floor;
  r.waypoints.push_back(w0);
  for (size_t k = 0; k < path.size(); ++k) {
    const map::GraphNode& nd = nodes[path[k]];
    RouteWaypoint w;
    w.p = nd.position;
    w.floor = nd.floor;
    w.node_id = nd.id;
    w.door = nd.kind == map::NodeKind::Door;
    const RouteWaypoint& prev = r.waypoints.back();
    if (prev.floor != w.floor) {
      // Name the link by the edge that joins the two nodes.
      w.transition = "elevator";
      if (k > 0) {
        for (int ei : plan_.incidentEdges(path[k - 1]))
          if (plan_.otherEnd(ei, path[k - 1]) == path[k] &&
              plan_.edges()[ei].kind == map::EdgeKind::Stairs)
            w.transition = "stairs";
      }
    } else if ((w.p - prev.p).norm() < 0.3) {
      r.waypoints.back().node_id = w.node_id;  // the pose is at the node already
      continue;
    }
    r.waypoints.push_back(w);
  }
  if (r.waypoints.size() == 1) r.waypoints.push_back(r.waypoints.front());
  if (p_.clearance_m > 0) keepClearance(&r);

  // Landmarks: signed doors and named places near the route, on the floors it visits.
  // One landmark per spoken name, whatever its case ("EXIT" on a sign, "Exit" as a place).
  std::set<std::string> seen;
  auto spoken_key = [](std::string name) {
    std::transform(name.begin(), name.end(), name.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return name;
  };
  auto near_route = [&](int floor, const Eigen::Vector2d& p) {
    for (size_t i = 0; i + 1 < r.waypoints.size(); ++i) {
      const auto& a = r.waypoints[i];
      const auto& b = r.waypoints[i + 1];
      if (a.floor != floor || b.floor != floor) continue;
      if (map::pointSegmentDistance(p, a.p, b.p) <= p_.landmark_corridor_m) return true;
    }
    return false;
  };
  auto dest_for_node = [&](int node) -> const map::Destination* {
    for (const auto& d : plan_.destinations())
      if (d.node == node) return &d;
    return nullptr;
  };
  for (int fi = 0; fi < static_cast<int>(plan_.floors().size()); ++fi) {
    for (const auto& door : plan_.floors()[fi].doors) {
      const int node = plan_.nodeIndex("n_" + door.id);
      const map::Destination* d = node >= 0 ? dest_for_node(node) : nullptr;
      const bool is_dest = d == &dest;
      if (!is_dest && !near_route(fi, door.position)) continue;
      if (!d && door.sign_text.empty()) continue;
      RouteLandmark lm;
      lm.id = door.id;
      lm.p = door.position;
      lm.floor = fi;
      if (d) {
        lm.name = d->name;
        lm.kind = map::toString(d->kind);
      } else {
        const bool numeric = std::all_of(door.sign_text.begin(), door.sign_text.end(),
                                         [](unsigned char c) { return std::isdigit(c); });
        lm.name = numeric ? "Room " + door.sign_text : door.sign_text;
        lm.kind = numeric ? "room" : "other";
      }
      if (seen.insert(spoken_key(lm.name)).second) r.landmarks.push_back(lm);
    }
  }
  for (const auto& d : plan_.destinations()) {
    if (seen.count(spoken_key(d.name)) || d.floor < 0) continue;
    if (&d != &dest && !near_route(d.floor, d.position)) continue;
    RouteLandmark lm;
    lm.id = d.id;
    lm.name = d.name;
    lm.kind = map::toString(d.kind);
    lm.p = d.position;
    lm.floor = d.floor;
    seen.insert(spoken_key(d.name));
    r.landmarks.push_back(lm);
  }
  addForeignAreas(&r, dest);
  r.finalize();
  return r;
}

namespace {

// Douglas-Peucker: indices of pts kept within tol of the polyline (first and last always).
void simplify(const std::vector<Eigen::Vector2d>& pts, size_t i, size_t j, double tol,
              std::vector<size_t>* keep) {
  double worst = -1;
  size_t at = i;
  for (size_t k = i + 1; k < j; ++k) {
    const double d = map::pointSegmentDistance(pts[k], pts[i], pts[j]);
    if (d > worst) {
      worst = d;
      at = k;
    }
  }
  if (worst <= tol) return;
  simplify(pts, i, at, tol, keep);
  keep->push_back(at);
  simplify(pts, at, j, tol, keep);
}

}  // namespace

void RoutePlanner::keepClearance(Route* r) const {
  // Each edge a -> b is a lateral offset profile o(s) over stations every ds along it. The
  // offset changes by at most one step (slope tan(bend / 2)) per station, so two pieces meet
  // at most at clearance_bend_deg; it is 0 at both ends. A dynamic programme picks the
  // profile that minimises the squared clearance deficit (required clearance: clearance_m,
  // tapering to 0 within clearance_m of the ends) plus a small cost per sideways step (so it
  // holds an offset between obstacles rather than weaving back to the edge), never through a place
  // nearer than clearance_min_m (tapered too) to a wall or obstacle.
  constexpr double kDs = 0.1;         // station spacing, m
  constexpr double kStepCost = 0.01;  // per sideways step: straight runs, not a wiggle
  constexpr double kOffCost = 0.001;  // per metre off the edge, per metre along it (ties)
  constexpr double kDeficitM = 0.05;  // deficit cost ((deficit / this)^2 per metre)
  const double c = p_.clearance_m;
  const double dq = kDs * std::tan(0.5 * p_.clearance_bend_deg * std::numbers::pi / 180.0);
  const int J = static_cast<int>(std::floor(p_.clearance_band_m / dq));
  std::vector<RouteWaypoint> out;
  out.push_back(r->waypoints.front());
  for (size_t i = 0; i + 1 < r->waypoints.size(); ++i) {
    const RouteWaypoint& wa = r->waypoints[i];
    const RouteWaypoint& wb = r->waypoints[i + 1];
    const Eigen::Vector2d a = wa.p, b = wb.p;
    const double len = (b - a).norm();
    const int f = wa.floor;
    auto finish = [&] { out.push_back(wb); };
    if (wa.floor != wb.floor || f < 0 || f >= static_cast<int>(plan_.floors().size()) ||
        len < 2 * c + 2 * kDs) {
      finish();
      continue;
    }
    const Eigen::Vector2d t = (b - a) / len, n(-t.y(), t.x());
    const int K = static_cast<int>(std::ceil(len / kDs));
    const double ds = len / K;
    auto clearance = [&](const Eigen::Vector2d& q) {
      return std::min(plan_.distanceToWall(f, q), plan_.distanceToObstacle(f, q));
    };
    auto required = [&](int k) { return std::min(c, std::min(k * ds, len - k * ds)); };
    // The edge itself clear enough: kept.
    bool short_of = false;
    for (int k = 1; k < K && !short_of; ++k)
      short_of = clearance(a + k * ds * t) < required(k) - 0.01;
    if (!short_of) {
      finish();
      continue;
    }
    const int W = 2 * J + 1;
    constexpr double kInfCost = std::numeric_limits<double>::infinity();
    std::vector<double> cost(static_cast<size_t>(K + 1) * W, kInfCost);
    std::vector<signed char> from(static_cast<size_t>(K + 1) * W, 0);
    auto at = [&](int k, int j) { return static_cast<size_t>(k) * W + (j + J); };
    cost[at(0, 0)] = 0;
    for (int k = 1; k <= K; ++k) {
      // Offsets reachable from both ends at this station.
      const int reach = std::min({J, k, K - k});
      const double req = required(k);
      const double hard = std::min(p_.clearance_min_m, req);
      for (int j = -reach; j <= reach; ++j) {
        double best = kInfCost;
        signed char via = 0;
        for (int dj = -1; dj <= 1; ++dj) {
          const int pj = j - dj;
          if (pj < -J || pj > J) continue;
          const double cc = cost[at(k - 1, pj)] + (dj != 0 ? kStepCost : 0.0);
          if (cc < best) {
            best = cc;
            via = static_cast<signed char>(dj);
          }
        }
        if (!std::isfinite(best)) continue;
        const double o = j * dq;
        const double d = clearance(a + k * ds * t + o * n);
        if (d < hard - 1e-9) continue;
        const double deficit = std::max(0.0, req - d) / kDeficitM;
        cost[at(k, j)] = best + ds * (deficit * deficit + kOffCost * std::abs(o));
        from[at(k, j)] = via;
      }
    }
    if (!std::isfinite(cost[at(K, 0)])) {  // no way round within the band: the edge as it is
      finish();
      continue;
    }
    std::vector<Eigen::Vector2d> pts(K + 1);
    for (int k = K, j = 0; k >= 0; --k) {
      pts[k] = a + k * ds * t + j * dq * n;
      j -= from[at(k, j)];
    }
    pts.front() = a;
    pts.back() = b;
    std::vector<size_t> keep = {0};
    simplify(pts, 0, pts.size() - 1, 0.04, &keep);
    keep.push_back(pts.size() - 1);
    // A bent edge must still be walkable (no wall crossed outside a doorway).
    bool ok = true;
    for (size_t k = 0; k + 1 < keep.size() && ok; ++k)
      ok = plan_.lineOfSight(f, pts[keep[k]], pts[keep[k + 1]], true);
    if (!ok) {
      finish();
      continue;
    }
    for (size_t k = 1; k + 1 < keep.size(); ++k) {
      RouteWaypoint w;
      w.p = pts[keep[k]];
      w.floor = f;
      out.push_back(w);
    }
    finish();
  }
  r->waypoints = std::move(out);
}

void RoutePlanner::addForeignAreas(Route* r, const map::Destination& dest) const {
  // Enclosed areas (rooms, toilets, lifts, stairs) on the route's floors that no point of
  // the route lies in: walking into one means the user has left the route. Corridors and
  // halls are left to the lateral off-route test (a corner cut at a junction is fine). The
  // destination's own room (behind its door) is not foreign: stepping into it is arriving.
  std::vector<std::set<int>> used(plan_.floors().size());
  std::set<int> floors;
  constexpr double kStepM = 0.2;
  for (size_t i = 0; i + 1 < r->waypoints.size(); ++i) {
    const auto& a = r->waypoints[i];
    const auto& b = r->waypoints[i + 1];
    if (a.floor != b.floor || a.floor < 0 || a.floor >= static_cast<int>(used.size())) continue;
    floors.insert(a.floor);
    const int n = std::max(1, static_cast<int>(std::ceil((b.p - a.p).norm() / kStepM)));
    for (int k = 0; k <= n; ++k) {
      const int area = plan_.areaAt(a.floor, a.p + (b.p - a.p) * (static_cast<double>(k) / n));
      if (area >= 0) used[a.floor].insert(area);
    }
  }
  std::set<std::string> own;
  if (dest.floor >= 0 && dest.floor < static_cast<int>(plan_.floors().size())) {
    for (const auto& door : plan_.floors()[dest.floor].doors)
      if (!door.area.empty() && plan_.nodeIndex("n_" + door.id) == dest.node) own.insert(door.area);
    if (const int a = plan_.areaAt(dest.floor, dest.position); a >= 0)
      own.insert(plan_.floors()[dest.floor].areas[a].id);
  }
  for (int f : floors) {
    const auto& areas = plan_.floors()[f].areas;
    for (int i = 0; i < static_cast<int>(areas.size()); ++i) {
      const map::Area& ar = areas[i];
      if (used[f].count(i) || (f == dest.floor && own.count(ar.id)) ||
          ar.kind == map::AreaKind::Corridor || ar.kind == map::AreaKind::Hall ||
          ar.kind == map::AreaKind::Open)
        continue;
      RouteArea ra;
      ra.id = ar.id;
      ra.name = ar.name;
      ra.floor = f;
      ra.polygon = ar.polygon;
      r->foreign_areas.push_back(std::move(ra));
    }
  }
}

}  // namespace wayfinder::nav
