// Building geometry from a floor plan. Walls are double-sided quads cut around open doors;
// decorations are decals a few millimetres in front of the wall.
#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <wayfinder/sim/scene.h>

namespace wayfinder::sim {

using Eigen::Vector3f;
using map::Vec2;

std::string SceneParams::validate() const {
  if (poster_spacing_m < 0) return "poster_spacing_m must be >= 0";
  if (!(sign_height_m > 0.5)) return "sign_height_m must be > 0.5";
  if (!(sign_width_m > 0.05) || !(sign_height_size_m > 0.03)) return "sign size too small";
  if (!(sign_gap_m >= 0)) return "sign_gap_m must be >= 0";
  if (!(decal_offset_m > 0)) return "decal_offset_m must be > 0";
  if (!(global_light > 0)) return "global_light must be > 0";
  return {};
}

int Scene::addTexture(Texture t) {
  textures_.push_back(std::move(t));
  return static_cast<int>(textures_.size()) - 1;
}

void Scene::addFaces(const std::vector<Face>& faces) {
  faces_.insert(faces_.end(), faces.begin(), faces.end());
}

void addBox(std::vector<Face>* out, const Vector3f& centre, const Eigen::Matrix3f& R,
            const Vector3f& half, int texture, float texels_per_m, float light, uint8_t person) {
  // Faces as (axis, sign): corners built CCW seen from outside.
  for (int axis = 0; axis < 3; ++axis) {
    for (int sgn = -1; sgn <= 1; sgn += 2) {
      const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
      Vector3f n = Vector3f::Zero(), e1 = Vector3f::Zero(), e2 = Vector3f::Zero();
      n[axis] = static_cast<float>(sgn);
      e1[a1] = half[a1];
      e2[a2] = half[a2];
      const Vector3f c = n.cwiseProduct(half);
      std::vector<Vector3f> v = {c - e1 - e2, c + e1 - e2, c + e1 + e2, c - e1 + e2};
      if (sgn < 0) std::reverse(v.begin(), v.end());
      for (auto& p : v) p = centre + R * p;
      Face f = makeFace(v, texture);
      f.normal = R * n;
      mapTiled(f, centre + R * (c - e1 - e2), R * e1.normalized(), R * e2.normalized(),
               texels_per_m);
      f.light_front = f.light_back = light;
      f.person = person;
      f.two_sided = false;
      out->push_back(f);
    }
  }
}

namespace {

struct Builder {
  const map::FloorPlan& plan;
  int floor;
  const SceneParams& P;
  uint64_t seed;
  Scene* scene;
  std::vector<Face> faces;
  std::map<std::string, int> materials;
  std::mt19937_64 rng;

  int material(const std::string& name) {
    auto it = materials.find(name);
    if (it != materials.end()) return it->second;
    const bool glossy = name == "tiles_large" || name == "steel";
    const int id = scene->addTexture(makeTexture(materialImage(name, seed), true, glossy));
    materials[name] = id;
    return id;
  }

  float lightAt(const Vec2& p) const {
    const int a = plan.areaAt(floor, p);
    const double l = a >= 0 ? plan.floors()[floor].areas[a].light : 0.8;
    return static_cast<float>(l * P.global_light);
  }

  // Vertical quad from a to b (plan points), z from z0 to z1, tiled material.
  void wallQuad(const Vec2& a, const Vec2& b, double z0, double z1, int tex, double u_offset) {
    if ((b - a).norm() < 1e-4 || z1 - z0 < 1e-4) return;
    const Vector3f A(a.x(), a.y(), z0), B(b.x(), b.y(), z0);
    const Vector3f C(b.x(), b.y(), z1), D(a.x(), a.y(), z1);
    Face f = makeFace({A, B, C, D}, tex);
    const Vector3f dir = (B - A).normalized();
    mapTiled(f, Vector3f(a.x(), a.y(), scene->ceilingHeight()) - dir * static_cast<float>(u_offset),
             dir, Vector3f(0, 0, -1), kMaterialTexelsPerM);
    const Vec2 n2(-(b - a).y(), (b - a).x());
    const Vec2 mid = 0.5 * (a + b), nn = n2.normalized();
    f.light_front = lightAt(mid + 0.1 * nn);
    f.light_back = lightAt(mid - 0.1 * nn);
    faces.push_back(f);
  }

  // A decal on a wall: centre (plan), normal direction (plan, unit), size, z centre.
  void decal(const Vec2& c, const Vec2& n, double w, double h, double zc, int tex, int cols,
             int rows, double offset) {
    const Vec2 p = c + offset * n;
    const Vector3f right(-n.y(), n.x(), 0);  // viewer facing the wall: right-hand side
    const Vector3f centre(p.x(), p.y(), zc);
    const Vector3f hr = right * static_cast<float>(w / 2), hu(0, 0, static_cast<float>(h / 2));
    Face f =
        makeFace({centre - hr - hu, centre + hr - hu, centre + hr + hu, centre - hr + hu}, tex);
    f.normal = Vector3f(n.x(), n.y(), 0);
    mapDecal(f, centre - hr + hu, 2 * hr, -2 * hu, cols, rows);
    f.light_front = f.light_back = lightAt(c + 0.2 * n);
    f.two_sided = false;
    faces.push_back(f);
  }

  void build() {
    const map::Floor& fl = plan.floors()[floor];
    const double H = fl.ceiling_height_m;
    // Walls, cut around open doors (the lintel above stays).
    const auto& segs = plan.wallSegments(floor);
    std::uniform_real_distribution<double> U01(0.0, 1.0);
    for (const auto& s : segs) {
      const map::Wall& w = fl.walls[s.wall];
      const double wh = w.height_m > 0 ? std::min(w.height_m, H) : H;
      const int tex = material(w.material.empty() ? "plaster" : w.material);
      const double len = (s.b - s.a).norm();
      const Vec2 dir = (s.b - s.a) / len;
      std::vector<std::pair<double, double>> gaps;  // along the segment, m
      for (const auto& d : fl.doors)
        if (d.open && d.wall == s.wall && d.wall_segment == s.segment) {
          const double c = (d.position - s.a).dot(dir);
          gaps.push_back({c - d.width_m / 2, c + d.width_m / 2});
          wallQuad(s.a + (c - d.width_m / 2) * dir, s.a + (c + d.width_m / 2) * dir,
                   std::min(d.height_m, wh), wh, tex, c - d.width_m / 2);
        }
      std::sort(gaps.begin(), gaps.end());
      double from = 0;
      const double u_off = 4.0 * U01(rng);
      for (auto [g0, g1] : gaps) {
        wallQuad(s.a + from * dir, s.a + std::max(from, g0) * dir, 0, wh, tex, from + u_off);
        from = std::max(from, g1);
      }
      wallQuad(s.a + from * dir, s.b, 0, wh, tex, from + u_off);
    }
    // Floors and ceilings per area (convex polygons; larger ones are fanned).
    const int ceil_tex = material("ceiling");
    for (const auto& a : fl.areas) {
      const int ftex = material(a.floor_material.empty() ? "lino" : a.floor_material);
      const float light = static_cast<float>(a.light * P.global_light);
      const auto& poly = a.polygon;
      const bool ccw = map::polygonArea(poly) > 0;
      const float z0 = static_cast<float>(a.floor_offset_m);
      for (size_t k = 1; k + 1 < poly.size(); k += 6) {
        std::vector<Vector3f> v = {Vector3f(poly[0].x(), poly[0].y(), z0)};
        for (size_t j = k; j < std::min(poly.size(), k + 7); ++j)
          v.push_back(Vector3f(poly[j].x(), poly[j].y(), z0));
        if (!ccw) std::reverse(v.begin(), v.end());
        Face f = makeFace(v, ftex);
        mapTiled(f, Vector3f(0, 0, z0), Vector3f(1, 0, 0), Vector3f(0, -1, 0), kMaterialTexelsPerM);
        f.light_front = f.light_back = light;
        faces.push_back(f);
        for (auto& p : v) p.z() = static_cast<float>(H);
        std::reverse(v.begin(), v.end());
        Face c = makeFace(v, ceil_tex);
        mapTiled(c, Vector3f(0, 0, H), Vector3f(1, 0, 0), Vector3f(0, 1, 0), kMaterialTexelsPerM);
        c.light_front = c.light_back = std::min(1.3f, light * 1.1f);
        faces.push_back(c);
      }
    }
    risers(fl, material("concrete"));
    // Obstacles: prisms standing on the floor level at their centre.
    for (const auto& o : fl.obstacles) {
      std::string m = o.material;
      if (m.empty()) m = o.kind == map::ObstacleKind::Pillar ? "concrete" : "wood";
      const int tex = material(m);
      auto fp = o.footprint;
      if (map::polygonArea(fp) < 0) std::reverse(fp.begin(), fp.end());
      Vec2 cen = Vec2::Zero();
      for (auto& p : fp) cen += p;
      cen /= static_cast<double>(fp.size());
      const float light = lightAt(cen + Vec2(0.01, 0.01));
      const float base = static_cast<float>(plan.floorOffsetAt(floor, cen));
      const float h = static_cast<float>(std::min(o.height_m, H - base)) + base;
      for (size_t i = 0; i < fp.size(); ++i) {
        const Vec2& a = fp[i];
        const Vec2& b = fp[(i + 1) % fp.size()];
        Face f = makeFace({Vector3f(a.x(), a.y(), base), Vector3f(b.x(), b.y(), base),
                           Vector3f(b.x(), b.y(), h), Vector3f(a.x(), a.y(), h)},
                          tex);
        const Vector3f dir = Vector3f(b.x() - a.x(), b.y() - a.y(), 0).normalized();
        mapTiled(f, Vector3f(a.x(), a.y(), h), dir, Vector3f(0, 0, -1), kMaterialTexelsPerM);
        f.light_front = f.light_back = light;
        f.two_sided = false;
        faces.push_back(f);
      }
      for (size_t k = 1; k + 1 < fp.size(); k += 6) {
        std::vector<Vector3f> v = {Vector3f(fp[0].x(), fp[0].y(), h)};
        for (size_t j = k; j < std::min(fp.size(), k + 7); ++j)
          v.push_back(Vector3f(fp[j].x(), fp[j].y(), h));
        Face f = makeFace(v, tex);
        mapTiled(f, Vector3f(0, 0, h), Vector3f(1, 0, 0), Vector3f(0, 1, 0), kMaterialTexelsPerM);
        f.light_front = f.light_back = light * 1.1f;
        f.two_sided = false;
        faces.push_back(f);
      }
    }
    doorsAndSigns(fl);
    decorations(fl);
    scene->addFaces(faces);
  }

  // Vertical faces where an area's floor level differs from its neighbour's (a step; 0
  // outside every area, where the walls start): two-sided quads between the two levels.
  void risers(const map::Floor& fl, int tex) {
    for (const auto& a : fl.areas) {
      if (a.floor_offset_m == 0.0) continue;
      const auto& poly = a.polygon;
      const bool ccw = map::polygonArea(poly) > 0;
      for (size_t i = 0; i < poly.size(); ++i) {
        const Vec2& p = poly[i];
        const Vec2& q = poly[(i + 1) % poly.size()];
        const double len = (q - p).norm();
        if (len < 1e-4) continue;
        const Vec2 dir = (q - p) / len;
        const Vec2 out = ccw ? Vec2(dir.y(), -dir.x()) : Vec2(-dir.y(), dir.x());
        const double other = plan.floorOffsetAt(floor, 0.5 * (p + q) + 0.02 * out);
        if (std::abs(other - a.floor_offset_m) < 1e-4) continue;
        const double lo = std::min(other, a.floor_offset_m), hi = std::max(other, a.floor_offset_m);
        wallQuad(p, q, lo, hi, tex, 0.0);
      }
    }
  }

  void doorsAndSigns(const map::Floor& fl) {
    const int frame_tex = material("steel");
    std::map<std::string, int> door_tex;  // repetitive buildings reuse one leaf
    bool repetitive = false;
    for (const auto& w : fl.walls) repetitive |= w.material.find("_repeat") != std::string::npos;
    for (const auto& d : fl.doors) {
      const Vec2 n(std::cos(d.facing_rad), std::sin(d.facing_rad));
      const Vec2 right(-n.y(), n.x());  // viewer's right when facing the door
      if (!d.open) {
        decal(d.position, n, d.width_m + 0.12, d.height_m + 0.06, (d.height_m + 0.06) / 2,
              frame_tex, 512, 512, P.decal_offset_m);
        const std::string key = repetitive ? "rep" : d.id;
        int tex;
        if (door_tex.count(key)) {
          tex = door_tex[key];
        } else {
          std::mt19937_64 r(repetitive ? 7 : rng());
          tex = scene->addTexture(makeTexture(doorImage(r), false));
          door_tex[key] = tex;
        }
        decal(d.position, n, d.width_m, d.height_m, d.height_m / 2, tex, 180, 420,
              2 * P.decal_offset_m);
      }
      if (d.sign_text.empty() || d.sign_side == map::SignSide::None) continue;
      std::mt19937_64 r(repetitive ? 11 : rng());
      const int stex = scene->addTexture(makeTexture(signImage(d.sign_text, r), false));
      Vec2 c = d.position;
      double zc = P.sign_height_m;
      double w = P.sign_width_m, h = P.sign_height_size_m;
      const double side = d.width_m / 2 + P.signBesideDoorM();
      switch (d.sign_side) {
        case map::SignSide::Right:
          c += side * right;
          break;
        case map::SignSide::Left:
          c -= side * right;
          break;
        case map::SignSide::Above:
          zc = std::min(d.height_m + 0.25, scene->ceilingHeight() - 0.2);
          if (d.sign_text.size() > 4) w *= 2.0, h *= 1.3;
          break;
        case map::SignSide::OnDoor:
          zc = 1.6;
          break;
        default:
          break;
      }
      decal(c, n, w, h, zc, stex, 256, 128, 3 * P.decal_offset_m);
      scene->addSign(
          {d.sign_text, Eigen::Vector3d(c.x(), c.y(), zc), Eigen::Vector3d(n.x(), n.y(), 0), w, h});
    }
  }

  // Posters and notice boards on walls that face corridors, halls and open areas.
  void decorations(const map::Floor& fl) {
    if (P.poster_spacing_m <= 0) return;
    std::uniform_real_distribution<double> U01(0.0, 1.0);
    bool repetitive = false;
    for (const auto& w : fl.walls) repetitive |= w.material.find("_repeat") != std::string::npos;
    int rep_tex = -1;
    for (const auto& s : plan.wallSegments(floor)) {
      const double len = (s.b - s.a).norm();
      if (len < 1.5) continue;
      const Vec2 dir = (s.b - s.a) / len;
      for (int side = -1; side <= 1; side += 2) {
        const Vec2 n = side * Vec2(-dir.y(), dir.x());
        const int a = plan.areaAt(floor, s.a + 0.5 * len * dir + 0.2 * n);
        if (a < 0 || fl.areas[a].kind == map::AreaKind::Room) continue;
        double x = repetitive ? 2.0 : P.poster_spacing_m * (0.3 + 0.7 * U01(rng));
        while (x < len - 0.8) {
          const bool board = !repetitive && U01(rng) < 0.3;
          const double w = board ? 1.2 : 0.6, h = board ? 0.8 : 0.85;
          bool clear = x - w / 2 > 0.2 && x + w / 2 < len - 0.2;
          const Vec2 c = s.a + x * dir;
          for (const auto& d : fl.doors)
            if ((d.position - c).norm() < d.width_m / 2 + w / 2 + 0.7) clear = false;
          if (plan.distanceToWall(floor, c + 0.3 * n) < 0.25) clear = false;
          if (clear) {
            int tex;
            if (repetitive && rep_tex >= 0) {
              tex = rep_tex;
            } else {
              std::mt19937_64 r(rng());
              tex = scene->addTexture(
                  makeTexture(board ? noticeBoardImage(r) : posterImage(r), false));
              if (repetitive) rep_tex = tex;
            }
            decal(c, n, w, h, board ? 1.5 : 1.55, tex, board ? 360 : 240, board ? 240 : 340,
                  P.decal_offset_m);
          }
          x += repetitive ? 4.0 : P.poster_spacing_m * (0.6 + 0.8 * U01(rng));
        }
      }
    }
  }
};

}  // namespace

Scene Scene::build(const map::FloorPlan& plan, int floor, const SceneParams& params,
                   uint64_t seed) {
  Scene scene;
  scene.ceiling_ = plan.floors().at(floor).ceiling_height_m;
  Builder b{plan, floor, params, seed, &scene, {}, {}, std::mt19937_64(seed * 7919 + 17)};
  b.build();
  return scene;
}

}  // namespace wayfinder::sim
