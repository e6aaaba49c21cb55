#pragma once
/// @file Floor plans: the building model shared by navigation (routing, floor-plan
/// localization) and the simulator (rendering). Format: docs/floorplan.md.
/// Coordinates: metres, x east, y north, z up, per floor; headings in radians CCW from +x.
/// A FloorPlan is immutable after loading; const methods are thread-safe.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

namespace wayfinder::map {

using Vec2 = Eigen::Vector2d;
/// A closed polygon ring; first point != last point in memory (the file repeats it).
using Polygon2 = std::vector<Vec2>;

/// What an area is used as.
enum class AreaKind { Room, Corridor, Open, Hall, Elevator, Stairs, Toilet, Other };
/// What a named destination is.
enum class DestinationKind {
  Room,
  Elevator,
  Stairs,
  Exit,
  Entrance,
  Toilet,
  HelpDesk,
  TicketGate,
  Shelf,
  Other
};
/// What an obstacle (a thing with a footprint standing on the floor) is.
enum class ObstacleKind { Furniture, Pillar, Shelf, Gate, Desk, Counter, Bench, Plant, Other };
/// Why a graph node exists.
enum class NodeKind { Door, Junction, Corner, Destination, Elevator, Stairs, Waypoint };
/// How an edge is traversed.
enum class EdgeKind { Walk, Elevator, Stairs };
/// Where a door's sign is, seen by a person standing in front of the door (on its
/// facing side) and looking at it.
enum class SignSide { Left, Right, Above, OnDoor, None };

/// A wall: a vertical surface along a metric 2D polyline, from the floor up to height_m.
struct Wall {
  std::string id;
  std::vector<Vec2> points;  ///< polyline vertices, m (>= 2)
  bool closed = false;       ///< last vertex joins the first
  double height_m = 0.0;     ///< wall height, m; 0 = the floor's ceiling height
  std::string material;      ///< rendering hint ("plaster", "tiles", "glass", ...), may be empty
};

/// One straight piece of a wall.
struct WallSegment {
  Vec2 a, b;         ///< end points, m
  int wall = -1;     ///< index into Floor::walls
  int segment = -1;  ///< segment index within the wall's polyline
};

/// A room, corridor or open area with a polygon outline.
struct Area {
  std::string id;
  AreaKind kind = AreaKind::Room;
  std::string number;          ///< room number as printed on signs ("305"), may be empty
  std::string name;            ///< human name ("Meeting room"), may be empty
  Polygon2 polygon;            ///< outline, m
  double light = 1.0;          ///< relative illumination (1 = normal office light, 0.3 = dim)
  std::string floor_material;  ///< rendering hint ("carpet", "tiles", "wood", ...)
  /// Level of this area's floor relative to the storey's elevation, m (-0.15 = a 15 cm
  /// step down into it). Where two areas with different offsets meet there is a step.
  double floor_offset_m = 0.0;
};

/// A door in a wall.
struct Door {
  std::string id;
  Vec2 position;            ///< centre of the opening on the wall line, m
  double width_m = 0.9;     ///< clear width, m
  double height_m = 2.1;    ///< height, m
  int wall = -1;            ///< index into Floor::walls (resolved at load)
  int wall_segment = -1;    ///< segment index within that wall
  double facing_rad = 0.0;  ///< heading of the door's front (the side its sign faces)
  std::string sign_text;    ///< text printed on the sign ("305"), may be empty
  SignSide sign_side = SignSide::Right;
  std::string area;   ///< id of the area the door leads into, may be empty
  bool open = false;  ///< rendered as an opening (true) or a closed door leaf
};

/// A feature corner (wall corner usable as a landmark).
struct Corner {
  std::string id;
  Vec2 position;           ///< m
  double angle_rad = 0.0;  ///< heading of the corner's bisector, into the free space
};

/// Furniture, pillars, shelves, gates: a prism over a footprint.
struct Obstacle {
  std::string id;
  ObstacleKind kind = ObstacleKind::Furniture;
  Polygon2 footprint;      ///< m
  double height_m = 0.75;  ///< m above the floor
  std::string material;    ///< rendering hint
};

/// A named place a user can ask for.
struct Destination {
  std::string id;
  std::string name;  ///< spoken name ("Room 305", "Elevator", "Help desk")
  DestinationKind kind = DestinationKind::Room;
  std::string number;  ///< room number, may be empty
  int floor = -1;      ///< index into FloorPlan::floors()
  int node = -1;       ///< index into FloorPlan::nodes()
  Vec2 position;       ///< m (the node's position unless given)
};

/// One storey.
struct Floor {
  std::string id;
  std::string name;
  double elevation_m = 0.0;       ///< floor level above the building's zero, m
  double ceiling_height_m = 2.8;  ///< floor to ceiling, m
  std::vector<Wall> walls;
  std::vector<Area> areas;
  std::vector<Door> doors;
  std::vector<Corner> corners;
  std::vector<Obstacle> obstacles;
};

/// A vertex of the walkable graph.
struct GraphNode {
  std::string id;
  int floor = -1;  ///< index into FloorPlan::floors()
  Vec2 position;   ///< m
  NodeKind kind = NodeKind::Junction;
  std::string ref;  ///< id of the door / destination / link it stands for, may be empty
};

/// An undirected edge of the walkable graph.
struct GraphEdge {
  int a = -1, b = -1;     ///< node indices
  double length_m = 0.0;  ///< walking length (planar distance unless given), m
  EdgeKind kind = EdgeKind::Walk;
};

/// Elevator or stairs joining nodes on different floors (one node per floor served).
struct FloorLink {
  std::string id;
  EdgeKind kind = EdgeKind::Elevator;
  std::vector<int> nodes;  ///< node indices, in floor order
};

/// Options for loading.
struct FloorPlanParams {
  double door_on_wall_tolerance_m = 0.05;  ///< max distance of a door centre from its wall, m
  double elevator_cost_m = 10.0;           ///< length given to elevator edges per floor, m
  double stairs_cost_factor = 2.0;         ///< stairs edge length per metre of height, m/m
  double derive_max_edge_m = 25.0;         ///< derived graph: longest visibility edge, m
  double derive_clearance_m = 0.25;        ///< derived graph: min distance of edges to walls, m
  /// Empty when valid; otherwise what is wrong.
  std::string validate() const;
};

/// A building: floors, named destinations and the walkable graph.
/// Immutable; const methods are thread-safe.
class FloorPlan {
 public:
  /// Parses and validates JSON text (docs/floorplan.md). Throws InputError naming the
  /// element, e.g. "door 'd305': not on any wall (nearest 0.42 m)". `source` prefixes messages.
  static FloorPlan fromJson(const std::string& json_text, const std::string& source = "floor plan",
                            const FloorPlanParams& params = {});

  const std::string& name() const { return name_; }
  const std::vector<Floor>& floors() const { return floors_; }
  const std::vector<Destination>& destinations() const { return destinations_; }
  const std::vector<GraphNode>& nodes() const { return nodes_; }
  const std::vector<GraphEdge>& edges() const { return edges_; }
  const std::vector<FloorLink>& links() const { return links_; }
  /// True when the graph's edges were derived from the geometry (no "edges" in the file).
  bool graphDerived() const { return graph_derived_; }

  /// Index of a floor by id, or -1.
  int floorIndex(const std::string& id) const;
  /// Index of a node by id, or -1.
  int nodeIndex(const std::string& id) const;
  /// Edges (indices into edges()) touching node i.
  const std::vector<int>& incidentEdges(int node) const { return adjacency_.at(node); }
  /// The other end of edge e seen from node i.
  int otherEnd(int edge, int node) const;

  /// Destination by id, room number, or name (case-insensitive), else nullptr.
  const Destination* findDestination(const std::string& query) const;
  /// All destinations of a kind, in file order.
  std::vector<const Destination*> destinationsOfKind(DestinationKind kind) const;
  /// Node nearest to p on a floor (straight-line distance), or -1 if the floor has none.
  int nearestNode(int floor, const Vec2& p) const;
  /// Doors on a floor with centre within radius_m of p, nearest first: (floor door index).
  std::vector<int> doorsNear(int floor, const Vec2& p, double radius_m) const;
  /// Every straight wall piece of a floor.
  const std::vector<WallSegment>& wallSegments(int floor) const { return segments_.at(floor); }
  /// Area containing p on a floor (the smallest if nested), or -1.
  int areaAt(int floor, const Vec2& p) const;
  /// Floor level at p relative to the storey's elevation (the offset of areaAt), m; 0 outside
  /// areas.
  double floorOffsetAt(int floor, const Vec2& p) const;
  /// Distance from p to the nearest wall on a floor, m (infinity if none).
  double distanceToWall(int floor, const Vec2& p) const;
  /// Distance from p to the nearest obstacle footprint on a floor, m (0 inside one, infinity
  /// if none).
  double distanceToObstacle(int floor, const Vec2& p) const;
  /// True when the straight segment p-q crosses no wall or obstacle footprint; with
  /// through_doors, crossing a wall inside a door's opening is allowed (walking paths).
  bool lineOfSight(int floor, const Vec2& p, const Vec2& q, bool through_doors = false) const;
  /// Number of connected components of the walkable graph.
  int componentCount() const;
  /// Component label of each node (0..componentCount()-1).
  const std::vector<int>& components() const { return component_; }

  /// Empty when the plan is consistent; otherwise the first problem, naming the element.
  std::string validate() const;

 private:
  friend class FloorPlanBuilder;
  std::string name_;
  std::vector<Floor> floors_;
  std::vector<Destination> destinations_;
  std::vector<GraphNode> nodes_;
  std::vector<GraphEdge> edges_;
  std::vector<FloorLink> links_;
  bool graph_derived_ = false;
  std::unordered_map<std::string, int> node_index_;
  std::vector<std::vector<int>> adjacency_;
  std::vector<std::vector<WallSegment>> segments_;
  std::vector<int> component_;
  int component_count_ = 0;
  FloorPlanParams params_;
  void buildIndexes();
};

/// Reads and validates a floor-plan JSON file. Throws IoError if unreadable,
/// InputError("<path>: <element>: <what>") if invalid.
FloorPlan loadFloorPlan(const std::string& path, const FloorPlanParams& params = {});

/// Names used in the file for the enums ("room", "help_desk", "pillar", ...).
std::string toString(AreaKind k);
std::string toString(DestinationKind k);
std::string toString(ObstacleKind k);
std::string toString(NodeKind k);
std::string toString(EdgeKind k);
std::string toString(SignSide k);

/// Geometry helpers shared by map users.
/// Distance from p to segment a-b, m; `closest` receives the nearest point if non-null.
double pointSegmentDistance(const Vec2& p, const Vec2& a, const Vec2& b, Vec2* closest = nullptr);
/// True if segments p1-p2 and q1-q2 intersect (touching counts).
bool segmentsIntersect(const Vec2& p1, const Vec2& p2, const Vec2& q1, const Vec2& q2);
/// Even-odd point-in-polygon test.
bool pointInPolygon(const Vec2& p, const Polygon2& poly);
/// Signed area (CCW positive), m^2.
double polygonArea(const Polygon2& poly);

}  // namespace wayfinder::map
