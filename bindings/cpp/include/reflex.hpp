/**
 * @file reflex.hpp
 * @brief Reflex for C++20: namespaced RAII classes over the C ABI of reflex.h.
 *
 * Header-only: include it, compile with -std=c++20 and link libreflex (shared or static).
 * Every class owns one C handle through a std::unique_ptr whose deleter is the matching
 * `reflex_*_free`: classes are move-only, a moved-from object is empty (`!obj`), and
 * destroying an empty object is a no-op. Calling a method on an empty object throws
 * reflex::Error with REFLEX_STATUS_NULL_POINTER (the C ABI refuses the NULL handle).
 *
 * Every failing call throws reflex::Error, which carries the C status (reflex_status) and the
 * library's message for the calling thread. Buffers cross the boundary as std::span (read or
 * written in place during the call, never kept) or std::vector (owned copies).
 *
 * Threading is the C ABI's: one object is used by one thread at a time; distinct objects may
 * be used from different threads in parallel. Units are SI; poses are 4x4 row-major.
 */
#ifndef REFLEX_HPP
#define REFLEX_HPP

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "reflex.h"

namespace reflex {

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// The outcome of a C call: the C enum, re-exported (REFLEX_STATUS_OK, REFLEX_STATUS_IO, ...).
using Status = reflex_status;

/// The C name of a status, e.g. "REFLEX_STATUS_IO" ("UNKNOWN" for a value that is none).
inline std::string_view status_name(Status status) noexcept {
  return reflex_status_name(static_cast<uint32_t>(status));
}

/// The last error message of the calling thread (empty after a successful call).
inline std::string last_error() {
  const size_t n = reflex_last_error(nullptr, 0);
  std::string message(n + 1, '\0');
  const size_t got = reflex_last_error(message.data(), message.size());
  message.resize(got < n ? got : n);
  return message;
}

/// A failed call: the status it returned and the library's message.
///
/// `what()` is "STATUS_NAME: message"; `status()` and `message()` give the two parts.
class Error : public std::runtime_error {
 public:
  /// An error with `status` and `message` (the wrapper's own checks use this too).
  Error(Status status, std::string message)
      : std::runtime_error(std::string(reflex::status_name(status)) + ": " + message),
        status_(status),
        message_(std::move(message)) {}

  /// The C status of the failed call (never REFLEX_STATUS_OK).
  [[nodiscard]] Status status() const noexcept { return status_; }
  /// The library's message alone (what(), without the status name).
  [[nodiscard]] const std::string& message() const noexcept { return message_; }
  /// The status's C name, e.g. "REFLEX_STATUS_SCENARIO".
  [[nodiscard]] std::string_view status_name() const noexcept {
    return reflex::status_name(status_);
  }

 private:
  Status status_;
  std::string message_;
};

/// Throws reflex::Error with the thread's last error message unless `status` is OK.
inline void check(Status status) {
  if (status != REFLEX_STATUS_OK) throw Error(status, last_error());
}

// ---------------------------------------------------------------------------------------------
// Versions and enums
// ---------------------------------------------------------------------------------------------

/// The library's version, e.g. "0.1.0".
inline std::string_view version() noexcept { return reflex_version(); }

/// The ABI version of the loaded library (compare with REFLEX_ABI_VERSION of the header).
inline uint32_t abi_version() noexcept { return reflex_abi_version(); }

/// Throws REFLEX_STATUS_INTERNAL when the loaded library's ABI differs from this header's.
inline void check_abi() {
  if (abi_version() != REFLEX_ABI_VERSION) {
    throw Error(REFLEX_STATUS_INTERNAL,
                "libreflex has ABI version " + std::to_string(abi_version()) +
                    ", reflex.h expects " + std::to_string(REFLEX_ABI_VERSION));
  }
}

/// The controller's state (values of reflex_state).
enum class State : int {
  Idle = REFLEX_STATE_IDLE,                  ///< Not started: inputs not ready yet.
  Executing = REFLEX_STATE_EXECUTING,        ///< Following the path at full speed.
  Slowed = REFLEX_STATE_SLOWED,              ///< Following the path at a reduced speed.
  Stopping = REFLEX_STATE_STOPPING,          ///< Decelerating to a stop.
  Stopped = REFLEX_STATE_STOPPED,            ///< Stopped, waiting for the path to clear.
  Replanning = REFLEX_STATE_REPLANNING,      ///< Asking the planner for a way on.
  Waiting = REFLEX_STATE_WAITING,            ///< Blocked: no path yet; retried when clear.
  Resuming = REFLEX_STATE_RESUMING,          ///< Accelerating back onto the path.
  Completed = REFLEX_STATE_COMPLETED,        ///< The task is done.
  Fault = REFLEX_STATE_FAULT,                ///< An input went bad: protective stop.
  Uncontrolled = REFLEX_STATE_UNCONTROLLED,  ///< The scenario runs without a controller.
};

/// Why the controller changed state (values of reflex_reason; the event log's `reason`).
enum class Reason : int {
  Start = REFLEX_REASON_START,
  SlowDown = REFLEX_REASON_SLOW_DOWN,
  SpeedRestored = REFLEX_REASON_SPEED_RESTORED,
  ProtectiveDistance = REFLEX_REASON_PROTECTIVE_DISTANCE,
  NearMiss = REFLEX_REASON_NEAR_MISS,
  CollisionPredicted = REFLEX_REASON_COLLISION_PREDICTED,
  Halted = REFLEX_REASON_HALTED,
  PathClear = REFLEX_REASON_PATH_CLEAR,
  PlanFound = REFLEX_REASON_PLAN_FOUND,
  NoPath = REFLEX_REASON_NO_PATH,
  AtSpeed = REFLEX_REASON_AT_SPEED,
  TaskComplete = REFLEX_REASON_TASK_COMPLETE,
  CameraStale = REFLEX_REASON_CAMERA_STALE,
  StaleFrame = REFLEX_REASON_STALE_FRAME,
  FrozenFrame = REFLEX_REASON_FROZEN_FRAME,
  FrameSize = REFLEX_REASON_FRAME_SIZE,
  DepthInvalid = REFLEX_REASON_DEPTH_INVALID,
  JointsStale = REFLEX_REASON_JOINTS_STALE,
  InputsRecovered = REFLEX_REASON_INPUTS_RECOVERED,
  ObstacleApproaching = REFLEX_REASON_OBSTACLE_APPROACHING,
  RetreatEnded = REFLEX_REASON_RETREAT_ENDED,
  NoRetreat = REFLEX_REASON_NO_RETREAT,
};

/// The kind of a controller event (values of reflex_event_kind).
enum class EventKind : int {
  StateChanged = REFLEX_EVENT_KIND_STATE_CHANGED,        ///< `from`, `to`, `reason` are set.
  WaypointReached = REFLEX_EVENT_KIND_WAYPOINT_REACHED,  ///< `waypoint`, `count` are set.
};

/// Clear, near miss or collision (values of reflex_detection).
enum class Detection : int {
  Clear = REFLEX_DETECTION_CLEAR,
  NearMiss = REFLEX_DETECTION_NEAR_MISS,
  Collision = REFLEX_DETECTION_COLLISION,
};

/// The static-environment filter (values of reflex_static_method).
enum class StaticMethod : uint32_t {
  Voxel = REFLEX_STATIC_METHOD_VOXEL,          ///< Radius rule on a voxel grid (default).
  KdTree = REFLEX_STATIC_METHOD_KDTREE,        ///< Radius rule on a k-d tree.
  Pixel = REFLEX_STATIC_METHOD_PIXEL,          ///< Per-pixel depth (fixed cameras).
  Reference = REFLEX_STATIC_METHOD_REFERENCE,  ///< Brute force, for comparisons only.
};

/// The axis a camera's field of view spans (values of reflex_fov_axis).
enum class FovAxis : uint32_t {
  Diagonal = REFLEX_FOV_AXIS_DIAGONAL,
  Horizontal = REFLEX_FOV_AXIS_HORIZONTAL,
  Vertical = REFLEX_FOV_AXIS_VERTICAL,
};

/// What a depth value measures (values of reflex_depth_kind).
enum class DepthKind : uint32_t {
  Radial = REFLEX_DEPTH_KIND_RADIAL,  ///< Along the pixel's ray from the optical centre.
  Planar = REFLEX_DEPTH_KIND_PLANAR,  ///< Along the optical axis (RealSense, ROS).
};

/// The snake_case name of a state, as in the event log ("executing", "fault", ...).
/// The C ABI has no such function, so the names live here.
inline std::string_view to_string(State state) noexcept {
  switch (state) {
    case State::Idle: return "idle";
    case State::Executing: return "executing";
    case State::Slowed: return "slowed";
    case State::Stopping: return "stopping";
    case State::Stopped: return "stopped";
    case State::Replanning: return "replanning";
    case State::Waiting: return "waiting";
    case State::Resuming: return "resuming";
    case State::Completed: return "completed";
    case State::Fault: return "fault";
    case State::Uncontrolled: return "uncontrolled";
  }
  return "unknown";
}

/// The snake_case name of a reason, as in the event log ("slow_down", ...), from the library.
inline std::string_view reason_name(Reason reason) noexcept {
  return reflex_reason_name(static_cast<uint32_t>(reason));
}

/// Same as reason_name().
inline std::string_view to_string(Reason reason) noexcept { return reason_name(reason); }

/// "clear", "near_miss" or "collision".
inline std::string_view to_string(Detection detection) noexcept {
  switch (detection) {
    case Detection::Clear: return "clear";
    case Detection::NearMiss: return "near_miss";
    case Detection::Collision: return "collision";
  }
  return "unknown";
}

/// A 4x4 row-major pose (`P_parent = T * P_child`).
using Pose = std::array<double, 16>;

/// The identity pose.
inline constexpr Pose identity_pose{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

/// An image size in pixels.
struct Size {
  uint32_t width = 0;   ///< Pixels per row.
  uint32_t height = 0;  ///< Rows.
  /// `width * height`: the number of values of one depth frame.
  [[nodiscard]] size_t pixels() const noexcept { return size_t{width} * height; }
  friend bool operator==(const Size&, const Size&) = default;
};

/// A file path as the UTF-8 text the C ABI takes: from a string (UTF-8) or from a
/// std::filesystem::path, through its u8string() (right on Windows too). This header does not
/// include <filesystem>: a host that uses it passes its paths as they are.
class FilePath {
 public:
  /// The empty path.
  FilePath() = default;
  /// A UTF-8 path (NULL is the empty path).
  FilePath(const char* path) : text_(path != nullptr ? path : "") {}
  /// A UTF-8 path.
  FilePath(std::string_view path) : text_(path) {}
  /// A UTF-8 path.
  FilePath(std::string path) : text_(std::move(path)) {}
  /// A std::filesystem::path (or any type with u8string()).
  template <class P>
    requires requires(const P& p) { p.u8string(); }
  FilePath(const P& path) {
    const auto u8 = path.u8string();
    text_.assign(u8.begin(), u8.end());
  }

  /// The UTF-8 text.
  [[nodiscard]] const std::string& str() const noexcept { return text_; }
  /// The UTF-8 text, NUL-terminated.
  [[nodiscard]] const char* c_str() const noexcept { return text_.c_str(); }
  /// Whether the path is empty.
  [[nodiscard]] bool empty() const noexcept { return text_.empty(); }

 private:
  std::string text_;
};

namespace detail {

template <class T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const noexcept { Free(p); }
};

/// An owned C handle: freed by `Free` (which accepts NULL), move-only, NULL after a move.
template <class T, void (*Free)(T*)>
using Handle = std::unique_ptr<T, Deleter<T, Free>>;

/// Reads a string through a C "copy into buf, return the full length" function.
template <class F>
std::string read_string(F&& copy) {
  const size_t n = copy(nullptr, size_t{0});
  std::string s(n + 1, '\0');
  const size_t got = copy(s.data(), s.size());
  s.resize(got < n ? got : n);
  return s;
}

}  // namespace detail

class Path;
class Controller;

// ---------------------------------------------------------------------------------------------
// Engine: one robot model and its cameras, frame by frame
// ---------------------------------------------------------------------------------------------

/// Parameters of a new Engine. The defaults are the library's (reflex_engine_config_default).
struct EngineConfig {
  /// The robot's URDF file. Required.
  FilePath urdf_path;
  /// Folders searched for `package://NAME/...` mesh URIs, in order.
  std::vector<FilePath> package_roots;
  /// The robot's base in the world; empty for the identity.
  std::optional<Pose> base_to_world;
  /// Padding around the robot for the robot filter, metres.
  double padding = 0.0;
  /// Below this distance an obstacle point is a near miss, metres.
  double clearance = 0.0;
  /// A point within this distance of the static baseline is static, metres.
  double static_radius = 0.0;
  /// The static filter.
  StaticMethod static_method = StaticMethod::Voxel;
  /// The robot's SRDF (pairs not checked for self-collision when planning); empty: the pairs
  /// are computed from the URDF at the first plan.
  FilePath srdf_path;

  /// The library's defaults, no URDF.
  EngineConfig() {
    reflex_engine_config c;
    check(reflex_engine_config_default(&c));
    padding = c.padding;
    clearance = c.clearance;
    static_radius = c.static_radius;
    static_method = static_cast<StaticMethod>(c.static_method);
  }
  /// The library's defaults for the robot in `urdf`.
  explicit EngineConfig(FilePath urdf) : EngineConfig() { urdf_path = std::move(urdf); }
};

/// A depth camera. Camera frame: X down the image rows, Y to the image's left, Z forward.
struct Camera {
  uint32_t width = 0;                    ///< Image width, pixels.
  uint32_t height = 0;                   ///< Image height, pixels.
  double fov_deg = 0.0;                  ///< FOV across `fov_axis`; 0 to use fx, fy, cx, cy.
  FovAxis fov_axis = FovAxis::Diagonal;  ///< The axis `fov_deg` spans.
  double fx = 0.0, fy = 0.0;             ///< Focal lengths, pixels (when `fov_deg` is 0).
  double cx = 0.0, cy = 0.0;             ///< Principal point, pixels (when `fov_deg` is 0).
  DepthKind depth_kind = DepthKind::Radial;  ///< What depth values measure.
  double min_range = 0.0;                ///< Valid depth range, metres.
  double max_range = 0.0;                ///< 0: no upper limit.
  Pose camera_to_world = identity_pose;  ///< `P_world = T * P_camera`, row-major.
};

/// The result of one processed frame (reflex_report).
struct Report {
  Detection state = Detection::Clear;  ///< Clear, near miss or collision.
  /// Smallest robot-obstacle distance, metres; INFINITY when none is within 1 m.
  double min_distance = 0.0;
  int32_t link_index = -1;                ///< The closest link, -1 when none.
  std::array<double, 3> closest_on_link{};   ///< On that link, world frame, metres.
  std::array<double, 3> closest_obstacle{};  ///< The obstacle point, world frame, metres.
  size_t points_generated = 0;            ///< Points back-projected from valid pixels.
  size_t after_robot_filter = 0;          ///< Left after the robot filter.
  size_t after_static_filter = 0;         ///< Left after the static filter.
  size_t obstacle_points = 0;             ///< Left after dropping noise clusters.
  size_t clusters = 0;                    ///< Obstacle clusters.
  double seconds = 0.0;                   ///< Processing time of the frame.
};

/// A planned, time-parameterised path (from Engine::plan). Move-only.
class Path {
 public:
  /// An empty path (no handle).
  Path() = default;
  Path(Path&&) noexcept = default;
  Path& operator=(Path&&) noexcept = default;
  Path(const Path&) = delete;
  Path& operator=(const Path&) = delete;
  ~Path() = default;

  /// Whether this object holds a path.
  explicit operator bool() const noexcept { return handle_ != nullptr; }
  /// The C handle (still owned by this object).
  [[nodiscard]] const reflex_path* get() const noexcept { return handle_.get(); }

  /// Values per joint vector (the engine's dof when planned).
  [[nodiscard]] size_t dof() const noexcept { return dof_; }
  /// Number of waypoints, start and goal included (0 for an empty path).
  [[nodiscard]] size_t size() const noexcept { return reflex_path_len(handle_.get()); }
  /// Duration at the robot's limits, seconds (0 for an empty path).
  [[nodiscard]] double duration() const noexcept { return reflex_path_duration(handle_.get()); }

  /// Waypoint `index`; REFLEX_STATUS_OUT_OF_RANGE past the last.
  [[nodiscard]] std::vector<double> waypoint(size_t index) const {
    std::vector<double> q(dof_);
    check(reflex_path_waypoint(handle_.get(), index, q.data(), q.size()));
    return q;
  }
  /// Every waypoint, in order.
  [[nodiscard]] std::vector<std::vector<double>> waypoints() const {
    std::vector<std::vector<double>> all;
    const size_t n = size();
    all.reserve(n);
    for (size_t i = 0; i < n; i++) all.push_back(waypoint(i));
    return all;
  }
  /// The joints at `t` seconds along the path (clamped to its duration).
  [[nodiscard]] std::vector<double> sample(double t) const {
    std::vector<double> q(dof_);
    sample(t, q);
    return q;
  }
  /// The joints at `t` into `out` (`out.size()` must be dof()).
  void sample(double t, std::span<double> out) const {
    check(reflex_path_sample(handle_.get(), t, out.data(), out.size()));
  }

 private:
  friend class Engine;
  Path(reflex_path* p, size_t dof) : handle_(p), dof_(dof) {}
  detail::Handle<reflex_path, reflex_path_free> handle_;
  size_t dof_ = 0;
};

/// One robot model and its cameras: filter depth frames and measure separation, frame by
/// frame, and plan around what the last frame showed. Move-only.
class Engine {
 public:
  /// An empty engine (no handle).
  Engine() = default;
  /// Loads the URDF (and its meshes) and checks every parameter.
  explicit Engine(const EngineConfig& config) {
    std::vector<const char*> root_ptrs;
    root_ptrs.reserve(config.package_roots.size());
    for (const auto& r : config.package_roots) root_ptrs.push_back(r.c_str());

    reflex_engine_config c;
    check(reflex_engine_config_default(&c));
    c.urdf_path = config.urdf_path.c_str();
    c.package_roots = root_ptrs.empty() ? nullptr : root_ptrs.data();
    c.package_root_count = root_ptrs.size();
    c.base_to_world = config.base_to_world ? config.base_to_world->data() : nullptr;
    c.padding = config.padding;
    c.clearance = config.clearance;
    c.static_radius = config.static_radius;
    c.static_method = static_cast<uint32_t>(config.static_method);
    c.srdf_path = config.srdf_path.empty() ? nullptr : config.srdf_path.c_str();
    reflex_engine* raw = nullptr;
    check(reflex_engine_new(&c, &raw));
    handle_.reset(raw);
  }
  Engine(Engine&&) noexcept = default;
  Engine& operator=(Engine&&) noexcept = default;
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;
  ~Engine() = default;

  /// Whether this object holds an engine.
  explicit operator bool() const noexcept { return handle_ != nullptr; }
  /// The C handle (still owned by this object).
  [[nodiscard]] reflex_engine* get() const noexcept { return handle_.get(); }

  /// Values per joint vector.
  [[nodiscard]] size_t dof() const {
    size_t n = 0;
    check(reflex_engine_dof(handle_.get(), &n));
    return n;
  }
  /// Number of links.
  [[nodiscard]] size_t link_count() const {
    size_t n = 0;
    check(reflex_engine_link_count(handle_.get(), &n));
    return n;
  }
  /// The name of link `index` (as in Report::link_index).
  [[nodiscard]] std::string link_name(size_t index) const {
    // reflex_engine_link_name has no size query: grow the buffer until the name fits.
    std::string buf(64, '\0');
    for (;;) {
      const Status s = reflex_engine_link_name(handle_.get(), index, buf.data(), buf.size());
      if (s == REFLEX_STATUS_WRONG_LENGTH) {
        buf.assign(buf.size() * 2, '\0');
        continue;
      }
      check(s);
      buf.resize(buf.find('\0'));
      return buf;
    }
  }
  /// Every link's name, by index.
  [[nodiscard]] std::vector<std::string> link_names() const {
    std::vector<std::string> names;
    const size_t n = link_count();
    names.reserve(n);
    for (size_t i = 0; i < n; i++) names.push_back(link_name(i));
    return names;
  }

  /// Adds a camera and returns its id (0, 1, ... in order of addition).
  uint32_t add_camera(const Camera& camera) {
    reflex_camera c{};
    c.width = camera.width;
    c.height = camera.height;
    c.fov_deg = camera.fov_deg;
    c.fov_axis = static_cast<uint32_t>(camera.fov_axis);
    c.fx = camera.fx;
    c.fy = camera.fy;
    c.cx = camera.cx;
    c.cy = camera.cy;
    c.depth_kind = static_cast<uint32_t>(camera.depth_kind);
    c.min_range = camera.min_range;
    c.max_range = camera.max_range;
    for (size_t i = 0; i < 16; i++) c.camera_to_world[i] = camera.camera_to_world[i];
    uint32_t id = 0;
    check(reflex_engine_add_camera(handle_.get(), &c, &id));
    return id;
  }

  /// The robot's joint state (dof() values); a new engine starts at home, zero clamped into
  /// the limits.
  [[nodiscard]] std::vector<double> joint_positions() const {
    std::vector<double> q(dof());
    check(reflex_engine_joint_positions(handle_.get(), q.data(), q.size()));
    return q;
  }

  /// Sets the robot's joint state (dof() values, within the URDF limits).
  void set_joint_positions(std::span<const double> q) {
    check(reflex_engine_set_joint_positions(handle_.get(), q.data(), q.size()));
  }

  /// Captures a camera's static baseline from one frame of the empty cell.
  void capture_baseline(uint32_t camera, std::span<const float> depth) {
    check(reflex_engine_capture_baseline(handle_.get(), camera, depth.data(), depth.size()));
  }

  /// Processes one depth frame of a camera (metres, row-major, width * height values).
  [[nodiscard]] Report process_frame(uint32_t camera, std::span<const float> depth) {
    reflex_report r{};
    check(reflex_engine_process_frame(handle_.get(), camera, depth.data(), depth.size(), &r));
    Report out;
    out.state = static_cast<Detection>(r.state);
    out.min_distance = r.min_distance;
    out.link_index = r.link_index;
    for (size_t i = 0; i < 3; i++) {
      out.closest_on_link[i] = r.closest_on_link[i];
      out.closest_obstacle[i] = r.closest_obstacle[i];
    }
    out.points_generated = r.points_generated;
    out.after_robot_filter = r.after_robot_filter;
    out.after_static_filter = r.after_static_filter;
    out.obstacle_points = r.obstacle_points;
    out.clusters = r.clusters;
    out.seconds = r.seconds;
    return out;
  }

  /// Plans a collision-free path from `from` to `to` around the last frame's obstacle
  /// points within `budget_s` seconds; REFLEX_STATUS_PLANNING_FAILED when none is found.
  [[nodiscard]] Path plan(std::span<const double> from, std::span<const double> to,
                          double budget_s) {
    if (from.size() != to.size()) {
      throw Error(REFLEX_STATUS_WRONG_LENGTH, "plan: from has " + std::to_string(from.size()) +
                                                  " values, to has " + std::to_string(to.size()));
    }
    reflex_path* raw = nullptr;
    check(reflex_engine_plan(handle_.get(), from.data(), to.data(), from.size(), budget_s, &raw));
    return Path(raw, from.size());
  }

  /// As plan, within `max_checks` configuration checks instead of seconds: the same query
  /// gives the same path (or the same failure) on every machine.
  [[nodiscard]] Path plan_checks(std::span<const double> from, std::span<const double> to,
                                 std::uint64_t max_checks) {
    if (from.size() != to.size()) {
      throw Error(REFLEX_STATUS_WRONG_LENGTH, "plan_checks: from has " +
                                                  std::to_string(from.size()) + " values, to has " +
                                                  std::to_string(to.size()));
    }
    reflex_path* raw = nullptr;
    check(reflex_engine_plan_checks(handle_.get(), from.data(), to.data(), from.size(), max_checks,
                                    &raw));
    return Path(raw, from.size());
  }

 private:
  detail::Handle<reflex_engine, reflex_engine_free> handle_;
};

// ---------------------------------------------------------------------------------------------
// Simulator: Reflex's cell simulator as a frame source
// ---------------------------------------------------------------------------------------------

/// Overrides of a scenario's settings (defaults keep the scenario's).
struct SimOptions {
  std::optional<uint64_t> seed;    ///< The seed instead of the scenario's.
  double duration = 0.0;           ///< Seconds instead of the scenario's (0: its own).
  Size camera_size{};              ///< Every camera's size (0 x 0: their own); both or neither.
  double max_camera_rate_hz = 0.0; ///< Upper bound on every camera's rate (0: none).
};

/// Sizes and clock of a simulation.
struct SimInfo {
  size_t dof = 0;            ///< The robot's joint count.
  size_t camera_count = 0;   ///< Cameras.
  double time_step = 0.0;    ///< Seconds per step.
  uint64_t total_steps = 0;  ///< Steps of the whole run.
  uint64_t seed = 0;         ///< The seed of every random number.
};

/// Which camera delivered a frame, and its stamp (a frozen camera repeats an old one).
struct Delivery {
  size_t camera = 0;   ///< Camera index.
  double stamp = 0.0;  ///< Capture time, seconds.
};

/// A delivered frame with its depth values (metres, row-major).
struct Frame {
  size_t camera = 0;         ///< Camera index.
  double stamp = 0.0;        ///< Capture time, seconds.
  std::vector<float> depth;  ///< width * height values.
};

/// The ground truth after a step.
struct GroundTruth {
  double time = 0.0;          ///< Simulated time, seconds.
  uint64_t step = 0;          ///< Steps taken.
  double min_distance = 0.0;  ///< True robot-obstacle distance, metres; INFINITY when none.
  uint64_t contacts = 0;      ///< Contacts so far (beginnings of contact).
  bool done = false;          ///< Whether the run has reached its duration.
};

/// A simulated cell (a scenario file): obstacles, virtual cameras with the scenario's faults,
/// ground truth. The host moves the robot and runs the Controller. A step, in this order:
/// begin_step(), set_joints(), capture() and delivered() per frame, the controller,
/// end_step(); next_event() after capture() and after end_step(). Move-only.
class Simulator {
 public:
  /// An empty simulator (no handle).
  Simulator() = default;
  Simulator(Simulator&&) noexcept = default;
  Simulator& operator=(Simulator&&) noexcept = default;
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;
  ~Simulator() = default;

  /// Opens a scenario file at time 0; REFLEX_STATUS_SCENARIO (file, line, column, field)
  /// or REFLEX_STATUS_IO on failure.
  [[nodiscard]] static Simulator open(const FilePath& scenario,
                                      const SimOptions& options = {}) {
    reflex_sim_options o{};
    o.override_seed = options.seed.has_value();
    o.seed = options.seed.value_or(0);
    o.duration = options.duration;
    o.camera_width = options.camera_size.width;
    o.camera_height = options.camera_size.height;
    o.max_camera_rate_hz = options.max_camera_rate_hz;
    reflex_sim* raw = nullptr;
    check(reflex_sim_open(scenario.c_str(), &o, &raw));
    Simulator s;
    s.handle_.reset(raw);
    return s;
  }

  /// Whether this object holds a simulation.
  explicit operator bool() const noexcept { return handle_ != nullptr; }
  /// The C handle (still owned by this object).
  [[nodiscard]] reflex_sim* get() const noexcept { return handle_.get(); }

  /// Sizes and clock.
  [[nodiscard]] SimInfo info() const {
    reflex_sim_info i{};
    check(reflex_sim_get_info(handle_.get(), &i));
    return SimInfo{i.dof, i.camera_count, i.time_step, i.total_steps, i.seed};
  }
  /// The robot's joints at time 0.
  [[nodiscard]] std::vector<double> start_joints() const {
    std::vector<double> q(info().dof);
    check(reflex_sim_start_joints(handle_.get(), q.data(), q.size()));
    return q;
  }
  /// Camera `camera`'s name in the scenario.
  [[nodiscard]] std::string camera_name(size_t camera) const {
    size_t n = 0;
    check(reflex_sim_camera_name(handle_.get(), camera, nullptr, 0, &n));
    std::string name(n + 1, '\0');
    check(reflex_sim_camera_name(handle_.get(), camera, name.data(), name.size(), &n));
    name.resize(n);
    return name;
  }
  /// Camera `camera`'s image size (after the options).
  [[nodiscard]] Size camera_size(size_t camera) const {
    Size s;
    check(reflex_sim_camera_size(handle_.get(), camera, &s.width, &s.height));
    return s;
  }

  /// Starts the next step (obstacles move) and returns its time, seconds;
  /// REFLEX_STATUS_OUT_OF_RANGE after the last step.
  double begin_step() {
    double t = 0.0;
    check(reflex_sim_begin_step(handle_.get(), &t));
    return t;
  }
  /// Places the robot at the host's joints.
  void set_joints(std::span<const double> q) {
    check(reflex_sim_set_joints(handle_.get(), q.data(), q.size()));
  }
  /// Captures every camera due now; returns the number of frames delivered.
  size_t capture() {
    size_t n = 0;
    check(reflex_sim_capture(handle_.get(), &n));
    return n;
  }
  /// Camera and stamp of the `index`-th delivered frame, without its pixels.
  [[nodiscard]] Delivery delivery(size_t index) const {
    Delivery d;
    check(reflex_sim_delivered(handle_.get(), index, &d.camera, &d.stamp, nullptr, 0));
    return d;
  }
  /// The `index`-th delivered frame into `depth`, resized to the camera's pixel count (its
  /// capacity is reused: no allocation once it is large enough).
  Delivery delivered(size_t index, std::vector<float>& depth) const {
    const Delivery d = delivery(index);
    depth.resize(camera_size(d.camera).pixels());
    delivered_into(index, depth);
    return d;
  }
  /// The `index`-th delivered frame into `depth`, which must hold exactly the camera's
  /// width * height values (REFLEX_STATUS_WRONG_LENGTH otherwise).
  Delivery delivered_into(size_t index, std::span<float> depth) const {
    Delivery d;
    check(reflex_sim_delivered(handle_.get(), index, &d.camera, &d.stamp, depth.data(),
                               depth.size()));
    return d;
  }
  /// The `index`-th delivered frame, copied.
  [[nodiscard]] Frame delivered(size_t index) const {
    Frame f;
    const Delivery d = delivered(index, f.depth);
    f.camera = d.camera;
    f.stamp = d.stamp;
    return f;
  }
  /// Ends the step: measures the ground truth.
  GroundTruth end_step() {
    reflex_ground_truth g{};
    check(reflex_sim_end_step(handle_.get(), &g));
    return GroundTruth{g.time, g.step, g.min_distance, g.contacts, g.done};
  }
  /// The oldest pending simulator event as its events.jsonl line (no newline), if any.
  std::optional<std::string> next_event() {
    bool available = false;
    check(reflex_sim_next_event(handle_.get(), &available));
    if (!available) return std::nullopt;
    reflex_sim* h = handle_.get();
    return detail::read_string([h](char* buf, size_t len) { return reflex_sim_event_json(h, buf, len); });
  }

 private:
  detail::Handle<reflex_sim, reflex_sim_free> handle_;
};

// ---------------------------------------------------------------------------------------------
// Controller: the reactive loop a host drives
// ---------------------------------------------------------------------------------------------

/// The protective separation distance `S_p` (ISO/TS 15066) and its terms, metres.
struct Separation {
  bool valid = false;           ///< Whether an obstacle is tracked (all 0 otherwise).
  double s_p = 0.0;             ///< `S_p`, the sum.
  double s_h = 0.0;             ///< Obstacle travel during reaction and stopping.
  double s_r = 0.0;             ///< Robot travel during the reaction time.
  double s_s = 0.0;             ///< Robot stopping distance.
  double c = 0.0;               ///< Intrusion distance.
  double z_d = 0.0;             ///< Sensing uncertainty.
  double z_r = 0.0;             ///< Robot position uncertainty.
  double obstacle_speed = 0.0;  ///< `v_h` used, m/s.
  double robot_speed = 0.0;     ///< `v_r` used, m/s.
};

/// What the host does for the next control period (Controller::tick).
struct Command {
  double t = 0.0;                    ///< Time of the tick, seconds.
  State state = State::Idle;         ///< State after the tick.
  Reason reason = Reason::Start;     ///< The reason of the last state change.
  double speed_scale = 0.0;          ///< Speed scale along the path at the setpoint, [0, 1].
  double target_scale = 0.0;         ///< The speed scale steered towards.
  bool stop = false;                 ///< Whether the robot must stop.
  bool new_path = false;             ///< Whether a replanned path began at this tick.
  bool on_detour = false;            ///< Whether the setpoint follows a replanned path.
  bool task_done = false;            ///< Whether the task has ended.
  double min_distance = 0.0;         ///< Measured separation, metres; INFINITY when none.
  Separation separation{};           ///< `S_p` of the nearest obstacle.
  std::vector<double> setpoint;      ///< Joint setpoint for `t + control_period`.
};

/// One controller event (a state change or a waypoint arrival) with its JSON line.
struct Event {
  EventKind kind = EventKind::StateChanged;  ///< What happened.
  double t = 0.0;                            ///< When, seconds.
  State from = State::Idle;                  ///< State changes: the state left.
  State to = State::Idle;                    ///< State changes: the state entered.
  Reason reason = Reason::Start;             ///< State changes: why.
  double min_distance = 0.0;                 ///< State changes: measured separation.
  double speed_scale = 0.0;                  ///< State changes: the speed scale then.
  uint32_t waypoint = 0;                     ///< Arrivals: the waypoint's index.
  uint64_t count = 0;                        ///< Arrivals: arrivals so far.
  std::string json;                          ///< The events.jsonl line, no newline.
};

/// The reactive controller: per control period push joints and frames, tick, follow the
/// setpoint, drain the events. Time comes only from the host. Move-only.
class Controller {
 public:
  /// An empty controller (no handle).
  Controller() = default;
  Controller(Controller&&) noexcept = default;
  Controller& operator=(Controller&&) noexcept = default;
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;
  ~Controller() = default;

  /// From configuration text (RON, as ControllerSpec in the README); paths in it resolve
  /// against `base_dir` (empty: the current directory). REFLEX_STATUS_SCENARIO with line,
  /// column and field when the text is invalid.
  [[nodiscard]] static Controller from_text(std::string_view config,
                                            const FilePath& base_dir = {}) {
    const std::string text(config);
    reflex_controller* raw = nullptr;
    check(reflex_controller_new(text.c_str(), base_dir.empty() ? nullptr : base_dir.c_str(), &raw));
    return Controller(raw);
  }
  /// From a configuration file; paths in it resolve against its folder.
  [[nodiscard]] static Controller open(const FilePath& config) {
    reflex_controller* raw = nullptr;
    check(reflex_controller_open(config.c_str(), &raw));
    return Controller(raw);
  }
  /// The controller a scenario describes, with each camera's baseline rendered from the
  /// empty cell (the one `reflex run` uses).
  [[nodiscard]] static Controller from_scenario(Simulator& sim) {
    reflex_controller* raw = nullptr;
    check(reflex_controller_from_scenario(sim.get(), &raw));
    return Controller(raw);
  }

  /// Whether this object holds a controller.
  explicit operator bool() const noexcept { return handle_ != nullptr; }
  /// The C handle (still owned by this object).
  [[nodiscard]] reflex_controller* get() const noexcept { return handle_.get(); }

  /// The robot's joint count (the length of every joint vector).
  [[nodiscard]] size_t dof() const {
    size_t n = 0;
    check(reflex_controller_dof(handle_.get(), &n));
    return n;
  }
  /// The number of cameras.
  [[nodiscard]] size_t camera_count() const {
    size_t n = 0;
    check(reflex_controller_camera_count(handle_.get(), &n));
    return n;
  }
  /// The index of the camera called `name`; REFLEX_STATUS_UNKNOWN_CAMERA lists the names.
  [[nodiscard]] size_t camera_index(std::string_view name) const {
    const std::string n(name);
    size_t i = 0;
    check(reflex_controller_camera_index(handle_.get(), n.c_str(), &i));
    return i;
  }
  /// A camera's image size: each frame has `pixels()` depth values.
  [[nodiscard]] Size camera_size(size_t camera) const {
    Size s;
    check(reflex_controller_camera_size(handle_.get(), camera, &s.width, &s.height));
    return s;
  }
  /// The state now.
  [[nodiscard]] State state() const {
    reflex_state s = REFLEX_STATE_IDLE;
    check(reflex_controller_state(handle_.get(), &s));
    return static_cast<State>(s);
  }
  /// The current joint setpoint (at creation: the task's start).
  [[nodiscard]] std::vector<double> setpoint() const {
    std::vector<double> q(dof());
    setpoint(q);
    return q;
  }
  /// The current joint setpoint into `q` (`q.size()` must be dof()).
  void setpoint(std::span<double> q) const {
    check(reflex_controller_setpoint(handle_.get(), q.data(), q.size()));
  }

  /// A camera's static baseline from `frame_count` frames of the cell without intruders,
  /// laid one after the other in `frames`, taken with the robot at `joints`.
  void set_baseline(size_t camera, std::span<const float> frames, size_t frame_count,
                    std::span<const double> joints) {
    baseline(reflex_controller_set_baseline, "set_baseline", camera, frames, frame_count, joints);
  }
  /// A camera's static baseline from separate frames (all of the camera's size).
  void set_baseline(size_t camera, std::span<const std::vector<float>> frames,
                    std::span<const double> joints) {
    const size_t per_frame = frames.empty() ? 0 : frames.front().size();
    std::vector<float> all;
    all.reserve(per_frame * frames.size());
    for (size_t k = 0; k < frames.size(); k++) {
      if (frames[k].size() != per_frame) {
        throw Error(REFLEX_STATUS_WRONG_LENGTH,
                    "set_baseline: frame " + std::to_string(k) + " has " +
                        std::to_string(frames[k].size()) + " values, frame 0 has " +
                        std::to_string(per_frame));
      }
      all.insert(all.end(), frames[k].begin(), frames[k].end());
    }
    set_baseline(camera, all, frames.size(), joints);
  }
  /// Adds a view to a camera's baseline: `frame_count` frames of the cell without intruders
  /// taken with the robot at another pose `joints`; it fills what the robot hid (or stood
  /// beside) in the views before. Needs a baseline set first.
  void add_baseline_view(size_t camera, std::span<const float> frames, size_t frame_count,
                         std::span<const double> joints) {
    baseline(reflex_controller_add_baseline_view, "add_baseline_view", camera, frames,
             frame_count, joints);
  }

  /// The robot's measured joints at host time `t` (seconds, never running backwards).
  void push_joints(double t, std::span<const double> q) {
    check(reflex_controller_push_joints(handle_.get(), t, q.data(), q.size()));
  }
  /// A depth frame of `camera` captured at `stamp`, arriving at host time `t`. Returns
  /// whether the watchdog took it: a frozen, stale or garbage frame is refused without an
  /// exception and faults the controller at the next tick.
  bool push_frame(size_t camera, double t, double stamp, std::span<const float> depth) {
    bool accepted = false;
    check(reflex_controller_push_frame(handle_.get(), camera, t, stamp, depth.data(),
                                       depth.size(), &accepted));
    return accepted;
  }

  /// One control step at host time `t` (after the last tick), into `out`: its setpoint is
  /// resized to dof() and overwritten (no allocation when `out` is reused across ticks).
  void tick(double t, Command& out) {
    if (out.setpoint.size() != dof_) out.setpoint.resize(dof_);
    reflex_command c{};
    check(reflex_controller_tick(handle_.get(), t, &c, out.setpoint.data(), out.setpoint.size()));
    out.t = c.t;
    out.state = static_cast<State>(c.state);
    out.reason = static_cast<Reason>(c.reason);
    out.speed_scale = c.speed_scale;
    out.target_scale = c.target_scale;
    out.stop = c.stop;
    out.new_path = c.new_path;
    out.on_detour = c.on_detour;
    out.task_done = c.task_done;
    out.min_distance = c.min_distance;
    const reflex_separation& s = c.separation;
    out.separation = Separation{s.valid, s.s_p, s.s_h, s.s_r, s.s_s, s.c, s.z_d, s.z_r,
                                s.obstacle_speed, s.robot_speed};
  }
  /// One control step at host time `t` (after the last tick).
  [[nodiscard]] Command tick(double t) {
    Command c;
    tick(t, c);
    return c;
  }

  /// Takes the oldest pending event, if any.
  std::optional<Event> next_event() {
    reflex_event e{};
    bool available = false;
    check(reflex_controller_next_event(handle_.get(), &e, &available));
    if (!available) return std::nullopt;
    Event out;
    out.kind = static_cast<EventKind>(e.kind);
    out.t = e.t;
    out.from = static_cast<State>(e.from);
    out.to = static_cast<State>(e.to);
    out.reason = static_cast<Reason>(e.reason);
    out.min_distance = e.min_distance;
    out.speed_scale = e.speed_scale;
    out.waypoint = e.waypoint;
    out.count = e.count;
    reflex_controller* h = handle_.get();
    out.json = detail::read_string(
        [h](char* buf, size_t len) { return reflex_controller_event_json(h, buf, len); });
    return out;
  }
  /// Takes every pending event, oldest first.
  std::vector<Event> drain_events() {
    std::vector<Event> all;
    while (auto e = next_event()) all.push_back(std::move(*e));
    return all;
  }

 private:
  using BaselineCall = reflex_status (*)(reflex_controller*, size_t, const float*, size_t, size_t,
                                         const double*, size_t);
  /// set_baseline and add_baseline_view: frames laid one after the other, checked to divide.
  void baseline(BaselineCall call, const char* what, size_t camera, std::span<const float> frames,
                size_t frame_count, std::span<const double> joints) {
    if (frame_count != 0 && frames.size() % frame_count != 0) {
      throw Error(REFLEX_STATUS_WRONG_LENGTH,
                  std::string(what) + ": " + std::to_string(frames.size()) + " values are not " +
                      std::to_string(frame_count) + " frames of equal size");
    }
    const size_t per_frame = frame_count == 0 ? 0 : frames.size() / frame_count;
    check(call(handle_.get(), camera, frames.data(), frame_count, per_frame, joints.data(),
               joints.size()));
  }
  explicit Controller(reflex_controller* raw) : handle_(raw) {
    // The joint count never changes: cached for tick()'s setpoint buffer.
    dof_ = dof();
  }
  detail::Handle<reflex_controller, reflex_controller_free> handle_;
  size_t dof_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Session: a whole scenario with Reflex's own controller in the loop (as `reflex run`)
// ---------------------------------------------------------------------------------------------

/// Where a session stands after a step.
struct SessionStatus {
  double time = 0.0;               ///< Simulated time, seconds.
  uint64_t step = 0;               ///< Steps taken.
  State state = State::Idle;       ///< The controller's state.
  double min_distance = 0.0;       ///< Measured separation, metres; INFINITY when none.
  double true_min_distance = 0.0;  ///< Ground truth, metres; INFINITY when none.
  uint64_t contacts = 0;           ///< Ground-truth contacts so far.
  bool done = false;               ///< Whether the scenario has reached its end.
};

/// A scenario run by Reflex itself (simulator and controller). Move-only.
class Session {
 public:
  /// An empty session (no handle).
  Session() = default;
  Session(Session&&) noexcept = default;
  Session& operator=(Session&&) noexcept = default;
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
  ~Session() = default;

  /// Opens a scenario file at time 0.
  [[nodiscard]] static Session open(const FilePath& scenario) {
    reflex_session* raw = nullptr;
    check(reflex_session_open(scenario.c_str(), &raw));
    Session s;
    s.handle_.reset(raw);
    return s;
  }

  /// Whether this object holds a session.
  explicit operator bool() const noexcept { return handle_ != nullptr; }
  /// The C handle (still owned by this object).
  [[nodiscard]] reflex_session* get() const noexcept { return handle_.get(); }

  /// Advances one time step (a finished session stays as it is).
  SessionStatus step() {
    reflex_session_status s{};
    check(reflex_session_step(handle_.get(), &s));
    return SessionStatus{s.time, s.step, static_cast<State>(s.state), s.min_distance,
                         s.true_min_distance, s.contacts, s.done};
  }

 private:
  detail::Handle<reflex_session, reflex_session_free> handle_;
};

}  // namespace reflex

#endif  // REFLEX_HPP
