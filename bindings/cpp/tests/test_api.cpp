// Tests of reflex.hpp: exceptions carry the library's status and message, handles are
// move-only and safe when empty, and a short simulator + controller loop is clean and
// deterministic. REFLEX_ROOT (the repository root) locates the robot and the scenarios.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "reflex.hpp"
#include "test_hooks.h" /* bindings/c/tests: reflex_engine_debug_panic, testing builds only */

namespace {

int failures = 0;
int checks = 0;

void fail_at(int line, const std::string& what) {
  std::fprintf(stderr, "test_api.cpp:%d: check failed: %s\n", line, what.c_str());
  failures++;
}

#define CHECK(cond)                              \
  do {                                           \
    checks++;                                    \
    if (!(cond)) fail_at(__LINE__, #cond);       \
  } while (0)

/// `body` must throw reflex::Error with `expected`, and its message must contain `needle`.
void expect_error(int line, reflex::Status expected, const std::string& needle,
                  const std::function<void()>& body) {
  checks++;
  try {
    body();
  } catch (const reflex::Error& e) {
    if (e.status() != expected) {
      fail_at(line, "threw " + std::string(e.status_name()) + ", expected " +
                        std::string(reflex::status_name(expected)) + " (" + e.message() + ")");
    } else if (e.message().find(needle) == std::string::npos) {
      fail_at(line, "message '" + e.message() + "' lacks '" + needle + "'");
    } else if (std::string(e.what()).find(std::string(reflex::status_name(expected))) != 0) {
      fail_at(line, "what() '" + std::string(e.what()) + "' does not start with the status name");
    }
    return;
  } catch (const std::exception& e) {
    fail_at(line, std::string("threw a non-reflex exception: ") + e.what());
    return;
  }
  fail_at(line, "no exception, expected " + std::string(reflex::status_name(expected)));
}

#define EXPECT_ERROR(status, needle, ...) expect_error(__LINE__, status, needle, [&] { (void)(__VA_ARGS__); })

std::string root() {
  const char* r = std::getenv("REFLEX_ROOT");
  return r != nullptr ? r : ".";
}

// Handles are move-only.
static_assert(!std::is_copy_constructible_v<reflex::Engine>);
static_assert(!std::is_copy_assignable_v<reflex::Engine>);
static_assert(!std::is_copy_constructible_v<reflex::Controller>);
static_assert(!std::is_copy_constructible_v<reflex::Simulator>);
static_assert(!std::is_copy_constructible_v<reflex::Path>);
static_assert(!std::is_copy_constructible_v<reflex::Session>);
static_assert(std::is_nothrow_move_constructible_v<reflex::Controller>);
static_assert(std::is_nothrow_move_assignable_v<reflex::Controller>);
static_assert(std::is_nothrow_move_constructible_v<reflex::Simulator>);
static_assert(std::is_nothrow_move_constructible_v<reflex::Engine>);
static_assert(std::is_nothrow_move_constructible_v<reflex::Path>);

/// A controller configuration: the quiet cell's robot and task, one small camera.
std::string config_text(const std::string& extra = "") {
  return R"((
    robot: (
        urdf: "assets/robots/reflex_arm6.urdf",
        base: XyzRpy(xyz: (0.0, 0.0, 0.75)),
    ),
    cameras: [
        (
            name: "top",
            model: Fov(width: 32, height: 24, fov_deg: 70.0),
            pose: LookAt(eye: (2.0, 1.4, 2.0), target: (0.35, 0.0, 0.9), up: (0.0, 0.0, 1.0)),
            rate_hz: 30.0,
        ),
    ],
    task: (
        waypoints: [
            (name: "approach", joints_deg: [28.6, 40.8, -15.0, 0.0, 64.1, 0.0]),
            (name: "place", joints_deg: [-37.9, 47.8, 2.5, 0.0, 39.8, 0.0]),
        ],
        velocity_scale: 0.3,
        acceleration: 4.0,
    ),
    control_period: 0.01,
))" + extra;
}

void test_errors_of_configuration() {
  // A field the configuration does not have: SCENARIO, with line, column and the field.
  std::string bad = config_text();
  bad.replace(bad.find("control_period"), 14, "control_perid");
  EXPECT_ERROR(REFLEX_STATUS_SCENARIO, "control_perid", reflex::Controller::from_text(bad, root()));
  const size_t at = bad.find("control_perid");
  const std::string line = std::to_string(1 + std::count(bad.begin(), bad.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
  EXPECT_ERROR(REFLEX_STATUS_SCENARIO, "<config>:" + line + ":", reflex::Controller::from_text(bad, root()));
  // A value that parses but cannot be used: SCENARIO naming the field.
  std::string negative = config_text();
  negative.replace(negative.find("0.01"), 4, "-0.5");
  EXPECT_ERROR(REFLEX_STATUS_SCENARIO, "control_period",
               reflex::Controller::from_text(negative, root()));
  // Broken syntax.
  EXPECT_ERROR(REFLEX_STATUS_SCENARIO, "<config>:1:", reflex::Controller::from_text("(robot: [", root()));
  // Missing files: IO with the path.
  EXPECT_ERROR(REFLEX_STATUS_IO, "no_such_controller.ron",
               reflex::Controller::open(root() + "/no_such_controller.ron"));
  EXPECT_ERROR(REFLEX_STATUS_IO, "no_such_scenario.ron",
               reflex::Simulator::open(root() + "/scenarios/no_such_scenario.ron"));
  // A bad option.
  reflex::SimOptions options;
  options.camera_size = {64, 0};
  EXPECT_ERROR(REFLEX_STATUS_INVALID_ARGUMENT, "both or neither",
               reflex::Simulator::open(root() + "/scenarios/quiet_cell.ron", options));
}

void test_controller_errors() {
  auto c = reflex::Controller::from_text(config_text(), root());
  CHECK(c);
  CHECK(c.dof() == 6);
  CHECK(c.camera_count() == 1);
  CHECK(c.camera_index("top") == 0);
  CHECK((c.camera_size(0) == reflex::Size{32, 24}));
  CHECK(c.state() == reflex::State::Idle);
  const std::vector<double> start = c.setpoint();
  CHECK(start.size() == 6);

  // Unknown cameras, by name and by index.
  EXPECT_ERROR(REFLEX_STATUS_UNKNOWN_CAMERA, "top", (void)c.camera_index("side"));
  EXPECT_ERROR(REFLEX_STATUS_UNKNOWN_CAMERA, "camera 3", (void)c.camera_size(3));
  std::vector<float> frame(32 * 24, 3.0f);
  EXPECT_ERROR(REFLEX_STATUS_UNKNOWN_CAMERA, "camera 5", c.push_frame(5, 0.0, 0.0, frame));

  // Wrong lengths.
  const std::vector<double> five(5, 0.0);
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "5 values", c.push_joints(0.0, five));
  std::vector<double> three(3);
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "len is 3", c.setpoint(three));
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "", c.set_baseline(0, frame, 5, start));
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "baseline joints", c.set_baseline(0, frame, 1, five));

  // NaN.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_ERROR(REFLEX_STATUS_INVALID_ARGUMENT, "not finite", c.push_joints(nan, start));
  std::vector<double> q = start;
  q[2] = nan;
  EXPECT_ERROR(REFLEX_STATUS_INVALID_ARGUMENT, "joint 2", c.push_joints(0.0, q));
  EXPECT_ERROR(REFLEX_STATUS_INVALID_ARGUMENT, "not finite", (void)c.tick(nan));

  // The baseline, then a good period.
  c.set_baseline(0, frame, 1, start);
  std::vector<std::vector<float>> two{frame, frame};
  c.set_baseline(0, two, start);
  std::vector<std::vector<float>> ragged{frame, std::vector<float>(7)};
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "frame 1", c.set_baseline(0, ragged, start));
  c.add_baseline_view(0, frame, 1, start);
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "", c.add_baseline_view(0, frame, 5, start));
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "baseline view joints", c.add_baseline_view(0, frame, 1, five));
  c.push_joints(1.0, start);
  c.push_frame(0, 1.0, 1.0, frame);
  reflex::Command cmd = c.tick(1.0);
  CHECK(cmd.t == 1.0);
  CHECK(cmd.setpoint.size() == 6);

  // A frame of the wrong size is the host's error (and a watchdog fault).
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "768", c.push_frame(0, 1.01, 1.01, std::vector<float>(10)));

  // Out of order: joints, frame stamps, ticks.
  EXPECT_ERROR(REFLEX_STATUS_OUT_OF_ORDER, "backwards", c.push_joints(0.5, start));
  EXPECT_ERROR(REFLEX_STATUS_OUT_OF_ORDER, "before the last tick", c.push_frame(0, 0.5, 0.5, frame));
  EXPECT_ERROR(REFLEX_STATUS_OUT_OF_ORDER, "after its arrival", c.push_frame(0, 1.02, 1.5, frame));
  EXPECT_ERROR(REFLEX_STATUS_OUT_OF_ORDER, "not after the last tick", (void)c.tick(1.0));
  EXPECT_ERROR(REFLEX_STATUS_OUT_OF_ORDER, "not after the last tick", (void)c.tick(0.5));

  // Events are mirrored faithfully: the JSON line names the same states as the struct.
  c.push_joints(1.02, start);
  (void)c.tick(1.02);
  for (const auto& e : c.drain_events()) {
    CHECK(!e.json.empty() && e.json.front() == '{' && e.json.back() == '}');
    if (e.kind == reflex::EventKind::StateChanged) {
      CHECK(e.json.find("\"to\":\"" + std::string(reflex::to_string(e.to)) + "\"") != std::string::npos);
      CHECK(e.json.find("\"reason\":\"" + std::string(reflex::reason_name(e.reason)) + "\"") !=
            std::string::npos);
    }
  }
  CHECK(!c.next_event().has_value());
}

void test_moves() {
  auto a = reflex::Controller::from_text(config_text(), root());
  auto b = reflex::Controller::from_text(config_text(), root());
  reflex_controller* raw_a = a.get();
  reflex::Controller moved(std::move(a));
  CHECK(!a);  // NOLINT(bugprone-use-after-move): the moved-from state is the point
  CHECK(a.get() == nullptr);
  CHECK(moved.get() == raw_a);
  CHECK(moved.dof() == 6);
  // Every call on an empty handle is a NULL_POINTER error, never a crash.
  EXPECT_ERROR(REFLEX_STATUS_NULL_POINTER, "controller is NULL", (void)a.dof());
  EXPECT_ERROR(REFLEX_STATUS_NULL_POINTER, "controller is NULL", (void)a.tick(0.0));
  EXPECT_ERROR(REFLEX_STATUS_NULL_POINTER, "controller is NULL", (void)a.next_event());
  // Move-assigning frees the old controller (leak checkers see it) and empties the source.
  b = std::move(moved);
  CHECK(!moved);
  CHECK(b.get() == raw_a);
  // Self-move-assignment through a reference keeps the handle alive.
  reflex::Controller& same = b;
  b = std::move(same);
  CHECK(b.get() == raw_a);
  // A default-constructed object is empty; destroying empty objects is a no-op.
  reflex::Controller empty;
  CHECK(!empty);
  {
    // Paths may be std::filesystem::path as well as strings.
    reflex::Simulator s = reflex::Simulator::open(std::filesystem::path(root()) / "scenarios" / "quiet_cell.ron",
                                                  {std::nullopt, 0.1, {16, 13}, 0.0});
    reflex::Simulator t(std::move(s));
    CHECK(!s);
    CHECK(t.info().dof == 6);
    EXPECT_ERROR(REFLEX_STATUS_NULL_POINTER, "sim is NULL", (void)s.info());
    EXPECT_ERROR(REFLEX_STATUS_NULL_POINTER, "sim is NULL", (void)reflex::Controller::from_scenario(s));
  }
  reflex::Path no_path;
  CHECK(!no_path);
  CHECK(no_path.size() == 0);
  CHECK(no_path.duration() == 0.0);
  EXPECT_ERROR(REFLEX_STATUS_NULL_POINTER, "path is NULL", (void)no_path.waypoint(0));
}

void test_engine() {
  reflex::EngineConfig config(root() + "/assets/robots/reflex_arm6.urdf");
  CHECK(config.clearance == 0.10);  // the library's default
  reflex::Engine engine(config);
  CHECK(engine.dof() == 6);
  const auto names = engine.link_names();
  CHECK(names.size() == engine.link_count());
  CHECK(!names.empty() && !names.front().empty());
  EXPECT_ERROR(REFLEX_STATUS_OUT_OF_RANGE, "link index", (void)engine.link_name(names.size()));
  reflex::EngineConfig no_srdf = config;
  no_srdf.srdf_path = "/no/such/robot.srdf";
  EXPECT_ERROR(REFLEX_STATUS_MODEL, "/no/such/robot.srdf", reflex::Engine{no_srdf});

  reflex::Camera cam;
  cam.width = 64;
  cam.height = 48;
  cam.fov_deg = 60.0;
  cam.fov_axis = reflex::FovAxis::Horizontal;
  cam.depth_kind = reflex::DepthKind::Planar;
  cam.camera_to_world = {1, 0, 0, 0.3, 0, -1, 0, 0, 0, 0, -1, 2.5, 0, 0, 0, 1};
  const uint32_t id = engine.add_camera(cam);
  CHECK(id == 0);
  std::vector<float> floor(64 * 48, 2.5f);
  EXPECT_ERROR(REFLEX_STATUS_NO_BASELINE, "", (void)engine.process_frame(id, floor));
  engine.capture_baseline(id, floor);
  const reflex::Report report = engine.process_frame(id, floor);
  CHECK(report.state == reflex::Detection::Clear);
  CHECK(std::isinf(report.min_distance));
  CHECK(report.link_index == -1);
  EXPECT_ERROR(REFLEX_STATUS_UNKNOWN_CAMERA, "camera id 7", (void)engine.process_frame(7, floor));
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "", (void)engine.process_frame(id, std::vector<float>(5)));
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "", engine.set_joint_positions(std::vector<double>(2)));
  CHECK(engine.joint_positions() == std::vector<double>(6, 0.0));  // home: zero is within the limits
  engine.set_joint_positions(std::vector<double>{0.1, 0.0, 0.0, 0.0, 0.0, 0.0});
  CHECK(engine.joint_positions().front() == 0.1);
  engine.set_joint_positions(std::vector<double>(6, 0.0));

  const std::vector<double> from(6, 0.0);
  const std::vector<double> to{0.5, 0.3, -0.2, 0.0, 0.4, 0.0};
  // A budget of checks, not seconds: the same path however fast the machine.
  reflex::Path path = engine.plan_checks(from, to, 2000000);
  CHECK(engine.plan_checks(from, to, 2000000).waypoints() == path.waypoints());
  CHECK(path);
  CHECK(path.size() >= 2);
  CHECK(path.duration() > 0.0);
  CHECK(path.waypoint(0) == from);
  CHECK(path.waypoints().back() == to);
  const std::vector<double> end = path.sample(path.duration() + 1.0);
  for (size_t i = 0; i < 6; i++) CHECK(std::fabs(end[i] - to[i]) < 1e-9);
  EXPECT_ERROR(REFLEX_STATUS_OUT_OF_RANGE, "waypoint", (void)path.waypoint(path.size()));
  EXPECT_ERROR(REFLEX_STATUS_INVALID_ARGUMENT, "finite",
               (void)path.sample(std::numeric_limits<double>::quiet_NaN()));
  EXPECT_ERROR(REFLEX_STATUS_INVALID_ARGUMENT, "budget_s", (void)engine.plan(from, to, -1.0));
  EXPECT_ERROR(REFLEX_STATUS_INVALID_ARGUMENT, "max_checks", (void)engine.plan_checks(from, to, 0));
  EXPECT_ERROR(REFLEX_STATUS_WRONG_LENGTH, "", (void)engine.plan(from, std::vector<double>(5), 1.0));
  reflex::Path other(std::move(path));
  CHECK(!path && other && other.size() >= 2);

  // A panic inside the library is an exception, and the engine is poisoned afterwards.
  std::fprintf(stderr, "test_api: a Rust panic message follows (reflex_engine_debug_panic, expected)\n");
  EXPECT_ERROR(REFLEX_STATUS_PANIC, "panic", reflex::check(reflex_engine_debug_panic(engine.get())));
  EXPECT_ERROR(REFLEX_STATUS_POISONED, "free it", (void)engine.dof());
}

/// A short host loop (simulator + controller, as examples/host_loop.cpp): its event lines.
struct LoopResult {
  std::vector<std::string> events;
  std::vector<reflex::State> states;
  reflex::GroundTruth truth;
  size_t frames = 0;
};

LoopResult run_loop(const std::string& scenario, reflex::SimOptions options) {
  LoopResult r;
  auto sim = reflex::Simulator::open(scenario, options);
  const reflex::SimInfo info = sim.info();
  auto controller = reflex::Controller::from_scenario(sim);
  CHECK(controller.dof() == info.dof);
  CHECK(controller.camera_count() == info.camera_count);
  for (size_t k = 0; k < info.camera_count; k++) {
    CHECK(sim.camera_size(k) == options.camera_size);
    CHECK(controller.camera_size(k) == options.camera_size);
    CHECK(controller.camera_index(sim.camera_name(k)) == k);
  }
  std::vector<double> q = controller.setpoint();
  CHECK(q.size() == info.dof);
  auto drain_sim = [&] {
    while (auto line = sim.next_event()) r.events.push_back(std::move(*line));
  };
  drain_sim();
  reflex::Command command;
  while (!r.truth.done) {
    const double t = sim.begin_step();
    sim.set_joints(q);
    const size_t n = sim.capture();
    drain_sim();
    controller.push_joints(t, q);
    for (size_t k = 0; k < n; k++) {
      const reflex::Frame frame = sim.delivered(k);
      CHECK(frame.depth.size() == options.camera_size.pixels());
      CHECK(frame.stamp <= t);
      controller.push_frame(frame.camera, t, frame.stamp, frame.depth);
      r.frames++;
    }
    controller.tick(t, command);
    for (auto& e : controller.drain_events()) {
      // The struct and the JSON line agree: the mirrored enums and to_string() are right.
      if (e.kind == reflex::EventKind::StateChanged) {
        CHECK(e.json.find("\"from\":\"" + std::string(reflex::to_string(e.from)) + "\"") != std::string::npos);
        CHECK(e.json.find("\"to\":\"" + std::string(reflex::to_string(e.to)) + "\"") != std::string::npos);
        CHECK(e.json.find("\"reason\":\"" + std::string(reflex::reason_name(e.reason)) + "\"") !=
              std::string::npos);
        r.states.push_back(e.to);
      }
      r.events.push_back(std::move(e.json));
    }
    r.truth = sim.end_step();
    drain_sim();
    q = command.setpoint;
  }
  EXPECT_ERROR(REFLEX_STATUS_OUT_OF_RANGE, "ended", (void)sim.begin_step());
  EXPECT_ERROR(REFLEX_STATUS_OUT_OF_RANGE, "delivery", (void)sim.delivered(99));
  return r;
}

void test_loop() {
  const std::string scenario = root() + "/scenarios/quiet_cell.ron";
  const reflex::SimOptions options{std::nullopt, 1.0, {64, 53}, 0.0};
  const LoopResult first = run_loop(scenario, options);
  CHECK(first.truth.contacts == 0);
  CHECK(first.truth.step == 100);
  CHECK(std::fabs(first.truth.time - 1.0) < 1e-9);
  CHECK(first.frames > 0);
  CHECK(first.events.size() > 2);
  CHECK(!first.events.empty() && first.events.front().find("scenario") != std::string::npos);
  const LoopResult second = run_loop(scenario, options);
  CHECK(first.events == second.events);  // determinism, line for line
  if (first.events != second.events) {
    for (size_t i = 0; i < first.events.size() && i < second.events.size(); i++) {
      if (first.events[i] != second.events[i]) {
        std::fprintf(stderr, "first difference at line %zu:\n  %s\n  %s\n", i + 1,
                     first.events[i].c_str(), second.events[i].c_str());
        break;
      }
    }
  }
}

void test_names() {
  CHECK(reflex::status_name(REFLEX_STATUS_OUT_OF_ORDER) == "REFLEX_STATUS_OUT_OF_ORDER");
  CHECK(reflex::reason_name(reflex::Reason::RetreatEnded) == "retreat_ended");
  CHECK(reflex::to_string(reflex::State::Fault) == "fault");
  CHECK(reflex::to_string(reflex::Detection::NearMiss) == "near_miss");
  CHECK(!reflex::version().empty());
  reflex::check_abi();
  reflex::Error e(REFLEX_STATUS_IO, "cannot read x");
  CHECK(std::string(e.what()) == "REFLEX_STATUS_IO: cannot read x");
  CHECK(e.status() == REFLEX_STATUS_IO && e.message() == "cannot read x");
  reflex::check(REFLEX_STATUS_OK);  // no throw
}

}  // namespace

int main() {
  const std::pair<const char*, void (*)()> tests[] = {
      {"names", test_names},
      {"errors of configuration", test_errors_of_configuration},
      {"controller errors", test_controller_errors},
      {"moves", test_moves},
      {"engine", test_engine},
      {"loop", test_loop},
  };
  for (const auto& [name, test] : tests) {
    const int before = failures;
    try {
      test();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "test %s: unexpected exception: %s\n", name, e.what());
      failures++;
    }
    std::printf("test_api: %-24s %s\n", name, failures == before ? "ok" : "FAILED");
    std::fflush(stdout);
  }
  if (failures != 0) {
    std::fprintf(stderr, "test_api: %d of %d checks failed\n", failures, checks);
    return 1;
  }
  std::printf("test_api: all checks passed (%d checks)\n", checks);
  return 0;
}
