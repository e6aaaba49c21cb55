// FloorPlan: indexes, queries, geometry helpers and validation. Parsing is in floorplan_json.cpp.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <queue>
#include <set>
#include <sstream>
#include <wayfinder/map/floorplan.h>

namespace wayfinder::map {

namespace {
std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
std::string fmtPoint(const Vec2& p) {
  std::ostringstream os;
  os.precision(3);
  os << "(" << p.x() << ", " << p.y() << ")";
  return os.str();
}
double cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }
}  // namespace

std::string FloorPlanParams::validate() const {
  if (!(door_on_wall_tolerance_m > 0)) return "door_on_wall_tolerance_m must be > 0";
  if (!(elevator_cost_m >= 0)) return "elevator_cost_m must be >= 0";
  if (!(stairs_cost_factor >= 0)) return "stairs_cost_factor must be >= 0";
  if (!(derive_max_edge_m > 0)) return "derive_max_edge_m must be > 0";
  if (!(derive_clearance_m >= 0)) return "derive_clearance_m must be >= 0";
  return {};
}

double pointSegmentDistance(const Vec2& p, const Vec2& a, const Vec2& b, Vec2* closest) {
  const Vec2 ab = b - a;
  const double len2 = ab.squaredNorm();
  double t = len2 > 0 ? (p - a).dot(ab) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  const Vec2 c = a + t * ab;
  if (closest) *closest = c;
  return (p - c).norm();
}

bool segmentsIntersect(const Vec2& p1, const Vec2& p2, const Vec2& q1, const Vec2& q2) {
  const double d1 = cross(q2 - q1, p1 - q1), d2 = cross(q2 - q1, p2 - q1);
  const double d3 = cross(p2 - p1, q1 - p1), d4 = cross(p2 - p1, q2 - p1);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0)))
    return true;
  constexpr double eps = 1e-12;
  auto on = [](const Vec2& a, const Vec2& b, const Vec2& p) {
    return std::min(a.x(), b.x()) - 1e-9 <= p.x() && p.x() <= std::max(a.x(), b.x()) + 1e-9 &&
           std::min(a.y(), b.y()) - 1e-9 <= p.y() && p.y() <= std::max(a.y(), b.y()) + 1e-9;
  };
  if (std::abs(d1) < eps && on(q1, q2, p1)) return true;
  if (std::abs(d2) < eps && on(q1, q2, p2)) return true;
  if (std::abs(d3) < eps && on(p1, p2, q1)) return true;
  if (std::abs(d4) < eps && on(p1, p2, q2)) return true;
  return false;
}

bool pointInPolygon(const Vec2& p, const Polygon2& poly) {
  bool inside = false;
  const size_t n = poly.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const Vec2& a = poly[i];
    const Vec2& b = poly[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) &&
        p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x())
      inside = !inside;
  }
  return inside;
}

double polygonArea(const Polygon2& poly) {
  double s = 0;
  for (size_t i = 0; i < poly.size(); ++i) s += cross(poly[i], poly[(i + 1) % poly.size()]);
  return 0.5 * s;
}

std::string toString(AreaKind k) {
  static const char* n[] = {"room",     "corridor", "open",   "hall",
                            "elevator", "stairs",   "toilet", "other"};
  return n[static_cast<int>(k)];
}
std::string toString(DestinationKind k) {
  static const char* n[] = {"room",   "elevator",  "stairs",      "exit",  "entrance",
                            "toilet", "help_desk", "ticket_gate", "shelf", "other"};
  return n[static_cast<int>(k)];
}
std::string toString(ObstacleKind k) {
  static const char* n[] = {"furniture", "pillar", "shelf", "gate", "desk",
                            "counter",   "bench",  "plant", "other"};
  return n[static_cast<int>(k)];
}
std::string toString(NodeKind k) {
  static const char* n[] = {"door",     "junction", "corner",  "destination",
                            "elevator", "stairs",   "waypoint"};
  return n[static_cast<int>(k)];
}
std::string toString(EdgeKind k) {
  static const char* n[] = {"walk", "elevator", "stairs"};
  return n[static_cast<int>(k)];
}
std::string toString(SignSide k) {
  static const char* n[] = {"left", "right", "above", "on_door", "none"};
  return n[static_cast<int>(k)];
}

void FloorPlan::buildIndexes() {
  node_index_.clear();
  for (size_t i = 0; i < nodes_.size(); ++i) node_index_[nodes_[i].id] = static_cast<int>(i);
  adjacency_.assign(nodes_.size(), {});
  for (size_t e = 0; e < edges_.size(); ++e) {
    const GraphEdge& ed = edges_[e];
    if (ed.a >= 0 && ed.a < static_cast<int>(nodes_.size()))
      adjacency_[ed.a].push_back(static_cast<int>(e));
    if (ed.b >= 0 && ed.b < static_cast<int>(nodes_.size()) && ed.b != ed.a)
      adjacency_[ed.b].push_back(static_cast<int>(e));
  }
  segments_.assign(floors_.size(), {});
  for (size_t f = 0; f < floors_.size(); ++f) {
    const auto& walls = floors_[f].walls;
    for (size_t w = 0; w < walls.size(); ++w) {
      const auto& pts = walls[w].points;
      const size_t n = pts.size();
      const size_t nseg = walls[w].closed ? n : (n > 0 ? n - 1 : 0);
      for (size_t s = 0; s < nseg; ++s)
        segments_[f].push_back(
            {pts[s], pts[(s + 1) % n], static_cast<int>(w), static_cast<int>(s)});
    }
  }
  component_.assign(nodes_.size(), -1);
  component_count_ = 0;
  for (size_t s = 0; s < nodes_.size(); ++s) {
    if (component_[s] >= 0) continue;
    std::queue<int> q;
    q.push(static_cast<int>(s));
    component_[s] = component_count_;
    while (!q.empty()) {
      const int u = q.front();
      q.pop();
      for (int e : adjacency_[u]) {
        const int v = otherEnd(e, u);
        if (v >= 0 && component_[v] < 0) {
          component_[v] = component_count_;
          q.push(v);
        }
      }
    }
    ++component_count_;
  }
}

int FloorPlan::floorIndex(const std::string& id) const {
  for (size_t i = 0; i < floors_.size(); ++i)
    if (floors_[i].id == id) return static_cast<int>(i);
  return -1;
}

int FloorPlan::nodeIndex(const std::string& id) const {
  auto it = node_index_.find(id);
  return it == node_index_.end() ? -1 : it->second;
}

int FloorPlan::otherEnd(int edge, int node) const {
  const GraphEdge& e = edges_.at(edge);
  return e.a == node ? e.b : e.a;
}

const Destination* FloorPlan::findDestination(const std::string& query) const {
  for (const auto& d : destinations_)
    if (d.id == query) return &d;
  for (const auto& d : destinations_)
    if (!d.number.empty() && d.number == query) return &d;
  const std::string q = lower(query);
  for (const auto& d : destinations_)
    if (lower(d.name) == q) return &d;
  return nullptr;
}

std::vector<const Destination*> FloorPlan::destinationsOfKind(DestinationKind kind) const {
  std::vector<const Destination*> out;
  for (const auto& d : destinations_)
    if (d.kind == kind) out.push_back(&d);
  return out;
}

int FloorPlan::nearestNode(int floor, const Vec2& p) const {
  int best = -1;
  double bd = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < nodes_.size(); ++i) {
    if (nodes_[i].floor != floor) continue;
    const double d = (nodes_[i].position - p).squaredNorm();
    if (d < bd) {
      bd = d;
      best = static_cast<int>(i);
    }
  }
  return best;
}

std::vector<int> FloorPlan::doorsNear(int floor, const Vec2& p, double radius_m) const {
  std::vector<std::pair<double, int>> hits;
  const auto& doors = floors_.at(floor).doors;
  for (size_t i = 0; i < doors.size(); ++i) {
    const double d = (doors[i].position - p).norm();
    if (d <= radius_m) hits.push_back({d, static_cast<int>(i)});
  }
  std::sort(hits.begin(), hits.end());
  std::vector<int> out;
  for (auto& h : hits) out.push_back(h.second);
  return out;
}

double FloorPlan::floorOffsetAt(int floor, const Vec2& p) const {
  const int a = areaAt(floor, p);
  return a >= 0 ? floors_.at(floor).areas[a].floor_offset_m : 0.0;
}

int FloorPlan::areaAt(int floor, const Vec2& p) const {
  int best = -1;
  double best_area = std::numeric_limits<double>::infinity();
  const auto& areas = floors_.at(floor).areas;
  for (size_t i = 0; i < areas.size(); ++i) {
    if (!pointInPolygon(p, areas[i].polygon)) continue;
    const double a = std::abs(polygonArea(areas[i].polygon));
    if (a < best_area) {
      best_area = a;
      best = static_cast<int>(i);
    }
  }
  return best;
}

double FloorPlan::distanceToWall(int floor, const Vec2& p) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& s : segments_.at(floor))
    best = std::min(best, pointSegmentDistance(p, s.a, s.b));
  return best;
}

double FloorPlan::distanceToObstacle(int floor, const Vec2& p) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& o : floors_.at(floor).obstacles) {
    const auto& fp = o.footprint;
    if (fp.size() >= 3 && pointInPolygon(p, fp)) return 0.0;
    for (size_t i = 0; i < fp.size(); ++i)
      best = std::min(best, pointSegmentDistance(p, fp[i], fp[(i + 1) % fp.size()]));
  }
  return best;
}

bool FloorPlan::lineOfSight(int floor, const Vec2& p, const Vec2& q, bool through_doors) const {
  const auto& doors = floors_.at(floor).doors;
  for (const auto& s : segments_.at(floor)) {
    if (!segmentsIntersect(p, q, s.a, s.b)) continue;
    if (!through_doors) return false;
    // Crossing point of the two lines (parallel overlaps count as blocked).
    const Vec2 r = q - p, d = s.b - s.a;
    const double den = cross(r, d);
    if (std::abs(den) < 1e-12) return false;
    const Vec2 x = p + cross(s.a - p, d) / den * r;
    bool in_door = false;
    for (const Door& dr : doors)
      in_door |= dr.wall == s.wall && dr.wall_segment == s.segment &&
                 (x - dr.position).norm() <= 0.5 * dr.width_m;
    if (!in_door) return false;
  }
  for (const auto& o : floors_.at(floor).obstacles) {
    const auto& fp = o.footprint;
    for (size_t i = 0; i < fp.size(); ++i)
      if (segmentsIntersect(p, q, fp[i], fp[(i + 1) % fp.size()])) return false;
  }
  return true;
}

int FloorPlan::componentCount() const { return component_count_; }

std::string FloorPlan::validate() const {
  if (std::string e = params_.validate(); !e.empty()) return "params: " + e;
  if (floors_.empty()) return "floors: the plan has no floor";
  std::set<std::string> floor_ids;
  std::unordered_map<std::string, std::string> room_numbers;  // number -> area id
  for (size_t f = 0; f < floors_.size(); ++f) {
    const Floor& fl = floors_[f];
    if (!floor_ids.insert(fl.id).second) return "floor '" + fl.id + "': duplicate id";
    if (!(fl.ceiling_height_m > 1.5))
      return "floor '" + fl.id + "': ceiling_height_m must be > 1.5";
    std::set<std::string> ids;
    auto dup = [&](const std::string& kind, const std::string& id) -> std::string {
      if (id.empty()) return kind + " on floor '" + fl.id + "': missing id";
      if (!ids.insert(kind + ":" + id).second) return kind + " '" + id + "': duplicate id";
      return {};
    };
    for (const Wall& w : fl.walls) {
      if (auto e = dup("wall", w.id); !e.empty()) return e;
      if (w.points.size() < 2) return "wall '" + w.id + "': needs at least 2 points";
      for (size_t i = 0; i + 1 < w.points.size(); ++i)
        if ((w.points[i + 1] - w.points[i]).norm() < 1e-6)
          return "wall '" + w.id + "': repeated point " + fmtPoint(w.points[i]);
    }
    for (const Area& a : fl.areas) {
      if (auto e = dup("area", a.id); !e.empty()) return e;
      if (a.polygon.size() < 3) return "area '" + a.id + "': polygon needs at least 3 corners";
      if (std::abs(polygonArea(a.polygon)) < 1e-6)
        return "area '" + a.id + "': polygon has no area";
      if (!(a.light >= 0)) return "area '" + a.id + "': light must be >= 0";
      if (!a.number.empty()) {
        auto [it, fresh] = room_numbers.emplace(a.number, a.id);
        if (!fresh)
          return "area '" + a.id + "': duplicate room number '" + a.number + "' (also area '" +
                 it->second + "')";
      }
    }
    for (const Obstacle& o : fl.obstacles) {
      if (auto e = dup("obstacle", o.id); !e.empty()) return e;
      if (o.footprint.size() < 3)
        return "obstacle '" + o.id + "': footprint needs at least 3 corners";
      if (!(o.height_m > 0)) return "obstacle '" + o.id + "': height_m must be > 0";
    }
    for (const Corner& c : fl.corners)
      if (auto e = dup("corner", c.id); !e.empty()) return e;
    for (const Door& d : fl.doors) {
      if (auto e = dup("door", d.id); !e.empty()) return e;
      if (!(d.width_m > 0.3 && d.width_m < 10)) return "door '" + d.id + "': width_m out of range";
      if (d.wall < 0) return "door '" + d.id + "': not on any wall";
      const auto& segs = segments_.at(f);
      double best = std::numeric_limits<double>::infinity();
      for (const auto& s : segs)
        if (s.wall == d.wall && s.segment == d.wall_segment)
          best = pointSegmentDistance(d.position, s.a, s.b);
      if (best > params_.door_on_wall_tolerance_m) {
        std::ostringstream os;
        os.precision(2);
        os << "door '" << d.id << "': not on any wall (nearest " << std::fixed << best
           << " m, wall '" << fl.walls.at(d.wall).id << "')";
        return os.str();
      }
    }
  }
  std::set<std::string> node_ids;
  for (const GraphNode& n : nodes_) {
    if (n.id.empty()) return "graph node: missing id";
    if (!node_ids.insert(n.id).second) return "node '" + n.id + "': duplicate id";
    if (n.floor < 0 || n.floor >= static_cast<int>(floors_.size()))
      return "node '" + n.id + "': unknown floor";
  }
  for (size_t e = 0; e < edges_.size(); ++e) {
    const GraphEdge& ed = edges_[e];
    if (ed.a < 0 || ed.b < 0 || ed.a >= static_cast<int>(nodes_.size()) ||
        ed.b >= static_cast<int>(nodes_.size()))
      return "edge " + std::to_string(e) + ": unknown node";
    if (!(ed.length_m >= 0) || !std::isfinite(ed.length_m))
      return "edge " + std::to_string(e) + " ('" + nodes_[ed.a].id + "' - '" + nodes_[ed.b].id +
             "'): length_m must be finite and >= 0";
  }
  std::set<std::string> dest_ids;
  std::unordered_map<std::string, std::string> dest_numbers;
  for (const Destination& d : destinations_) {
    if (!dest_ids.insert(d.id).second) return "destination '" + d.id + "': duplicate id";
    if (d.node < 0 || d.node >= static_cast<int>(nodes_.size()))
      return "destination '" + d.id + "': no graph node";
    if (!d.number.empty()) {
      auto [it, fresh] = dest_numbers.emplace(d.number, d.id);
      if (!fresh)
        return "destination '" + d.id + "': duplicate room number '" + d.number +
               "' (also destination '" + it->second + "')";
    }
  }
  // Reachability: every destination must lie in the component holding most destinations.
  if (!destinations_.empty()) {
    std::vector<int> count(component_count_, 0);
    for (const Destination& d : destinations_) ++count[component_[d.node]];
    const int main = static_cast<int>(std::max_element(count.begin(), count.end()) - count.begin());
    const Destination* ref = nullptr;
    for (const Destination& d : destinations_)
      if (component_[d.node] == main) {
        ref = &d;
        break;
      }
    for (const Destination& d : destinations_)
      if (component_[d.node] != main)
        return "destination '" + d.id + "' (node '" + nodes_[d.node].id +
               "'): unreachable from destination '" + ref->id + "' over the walkable graph";
  }
  return {};
}

}  // namespace wayfinder::map
