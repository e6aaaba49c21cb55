#pragma once
/// @file A textured 3D building floor made from a floor plan: walls (with open doorways),
/// floors and ceilings per area, furniture, pillars, door leaves, door signs with printed
/// numbers, posters and notice boards. World frame: the plan's x east, y north, z up from
/// the floor's level.

#include <cstdint>
#include <string>
#include <vector>
#include <wayfinder/map/floorplan.h>
#include <wayfinder/sim/raster.h>
#include <wayfinder/sim/texture.h>

namespace wayfinder::sim {

/// How to dress a floor.
struct SceneParams {
  double poster_spacing_m = 3.0;     ///< mean distance between wall decorations, m (0: none)
  double sign_height_m = 1.55;       ///< centre of door signs above the floor, m
  double sign_width_m = 0.40;        ///< m
  double sign_height_size_m = 0.20;  ///< m
  double sign_gap_m = 0.08;          ///< between a door's edge and its sign plate beside it, m
  /// Where a sign beside a door is: its centre this far beyond the door's half width, m
  /// (nav::signPosition's beside_door_m).
  double signBesideDoorM() const { return sign_gap_m + sign_width_m / 2; }
  double decal_offset_m = 0.004;  ///< decals stand this far in front of their wall, m
  double global_light = 1.0;      ///< multiplies every area's light
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// A door sign as rendered (for OCR tests): where its plate is in the world.
struct SignPlacement {
  std::string text;
  Eigen::Vector3d centre;  ///< world, m
  Eigen::Vector3d facing;  ///< unit normal of the readable side
  double width_m = 0.40;   ///< plate width, m
  double height_m = 0.20;  ///< plate height, m
};

/// The static geometry and textures of one floor. Immutable after build except that more
/// textures may be added (people) before rendering starts; not thread-safe while adding.
class Scene {
 public:
  /// Builds floor `floor` of `plan`; textures are seeded by `seed`.
  static Scene build(const map::FloorPlan& plan, int floor, const SceneParams& params,
                     uint64_t seed);

  const std::vector<Face>& faces() const { return faces_; }
  const std::vector<Texture>& textures() const { return textures_; }
  const std::vector<SignPlacement>& signs() const { return signs_; }
  /// Adds a texture and returns its index.
  int addTexture(Texture t);
  /// Adds faces (e.g. chairs for sitting people).
  void addFaces(const std::vector<Face>& faces);
  /// Records a sign placement (for OCR checks).
  void addSign(SignPlacement s) { signs_.push_back(std::move(s)); }
  /// Floor-to-ceiling height, m.
  double ceilingHeight() const { return ceiling_; }

 private:
  std::vector<Face> faces_;
  std::vector<Texture> textures_;
  std::vector<SignPlacement> signs_;
  double ceiling_ = 2.8;
};

/// Adds the 6 outward faces of an oriented box (centre, rotation, half sizes) to `out`.
/// Single-sided; texture tiled at texels_per_m.
void addBox(std::vector<Face>* out, const Eigen::Vector3f& centre, const Eigen::Matrix3f& R,
            const Eigen::Vector3f& half, int texture, float texels_per_m, float light,
            uint8_t person);

}  // namespace wayfinder::sim
