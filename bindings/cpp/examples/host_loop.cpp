// host_loop: a C++ host that runs its own robot and Reflex's reactive controller, taking its
// depth frames from Reflex's virtual cameras (reflex::Simulator). The C++ twin of
// bindings/c/examples/host_loop.c: same arguments, same calls in the same order, so the two
// write byte-identical events.jsonl files.
//
//   host_loop SCENARIO.ron EVENTS.jsonl [--size WxH] [--rate HZ] [--duration S]
//
// Per control period: the simulator moves its obstacles; the host's robot stands at the last
// setpoint (an ideal position-controlled arm that reaches each setpoint within the period);
// the virtual cameras render it; the host pushes its joint state and every delivered frame
// into the controller, ticks it, and takes the setpoint for the next period. Every event of
// the simulator and of the controller goes to EVENTS.jsonl in the order `reflex run` writes
// them. Prints the ground truth at the end; exits 0 when the run had no contact, 3 when it had
// one, 1 on an error (printing the error's status and message).
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "reflex.hpp"

namespace {

/// A command-line mistake (exit 1 with a usage message).
struct UsageError {
  std::string message;
};

struct Args {
  std::string scenario;
  std::string events;
  reflex::SimOptions options;
};

template <class T>
T parse_number(std::string_view text, std::string_view option) {
  const auto bad = [&] {
    return UsageError{std::string(option) + " takes a number, got '" + std::string(text) + "'"};
  };
  if constexpr (std::is_floating_point_v<T>) {
    // strtod, not std::from_chars: libc++ before 17 has no floating-point from_chars.
    const std::string s(text);
    char* end = nullptr;
    const double value = std::strtod(s.c_str(), &end);
    if (s.empty() || end != s.c_str() + s.size()) throw bad();
    return value;
  } else {
    T value{};
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (ec != std::errc{} || end != text.data() + text.size()) throw bad();
    return value;
  }
}

Args parse_args(int argc, char** argv) {
  if (argc < 3) {
    throw UsageError{"usage: host_loop SCENARIO.ron EVENTS.jsonl [--size WxH] [--rate HZ] [--duration S]"};
  }
  Args args{argv[1], argv[2], {}};
  for (int i = 3; i < argc; i += 2) {
    const std::string_view flag = argv[i];
    if (i + 1 >= argc) throw UsageError{std::string(flag) + " needs a value"};
    const std::string_view value = argv[i + 1];
    if (flag == "--size") {
      const auto x = value.find('x');
      if (x == std::string_view::npos) throw UsageError{"--size takes WxH, e.g. 128x106"};
      args.options.camera_size = {parse_number<uint32_t>(value.substr(0, x), flag),
                                  parse_number<uint32_t>(value.substr(x + 1), flag)};
    } else if (flag == "--rate") {
      args.options.max_camera_rate_hz = parse_number<double>(value, flag);
    } else if (flag == "--duration") {
      args.options.duration = parse_number<double>(value, flag);
    } else {
      throw UsageError{"unknown option " + std::string(flag)};
    }
  }
  return args;
}

/// Writes every pending simulator event to `out`.
void write_sim_events(reflex::Simulator& sim, std::ostream& out) {
  while (auto line = sim.next_event()) out << *line << '\n';
}

/// Writes every pending controller event to `out`, reporting each stop on stderr.
void write_controller_events(reflex::Controller& controller, std::ostream& out, uint64_t& stops) {
  while (auto event = controller.next_event()) {
    if (event->kind == reflex::EventKind::StateChanged && event->to == reflex::State::Stopping) {
      stops++;
      std::fprintf(stderr, "host_loop: t = %.2f s: stopping (%s), measured %.3f m\n", event->t,
                   std::string(reflex::reason_name(event->reason)).c_str(), event->min_distance);
    }
    out << event->json << '\n';
  }
}

int run(const Args& args) {
  std::ofstream out(args.events, std::ios::binary);
  if (!out) {
    std::cerr << "host_loop: cannot write " << args.events << "\n";
    return 1;
  }

  auto sim = reflex::Simulator::open(args.scenario, args.options);
  auto controller = reflex::Controller::from_scenario(sim);

  // The host's robot starts where the task starts.
  std::vector<double> q = controller.setpoint();
  write_sim_events(sim, out);

  reflex::GroundTruth truth;
  reflex::Command command;   // reused every tick: its setpoint buffer is allocated once
  std::vector<float> depth;  // likewise for the frames
  double worst_true = std::numeric_limits<double>::infinity();
  uint64_t stops = 0;
  while (!truth.done) {
    const double t = sim.begin_step();
    sim.set_joints(q);
    const size_t delivered = sim.capture();
    write_sim_events(sim, out);

    controller.push_joints(t, q);
    for (size_t k = 0; k < delivered; k++) {
      const reflex::Delivery frame = sim.delivered(k, depth);
      controller.push_frame(frame.camera, t, frame.stamp, depth);
    }
    controller.tick(t, command);
    write_controller_events(controller, out, stops);

    truth = sim.end_step();
    write_sim_events(sim, out);
    worst_true = std::fmin(worst_true, truth.min_distance);

    // The host's robot: a position-controlled arm that reaches the setpoint in one period.
    q = command.setpoint;
  }
  out.close();
  if (!out) {
    std::cerr << "host_loop: writing " << args.events << " failed\n";
    return 1;
  }
  std::printf("host_loop: %llu steps, %.2f s, contacts %llu, closest true distance %.3f m, %llu stops, final state %s\n",
              static_cast<unsigned long long>(truth.step), truth.time,
              static_cast<unsigned long long>(truth.contacts), worst_true,
              static_cast<unsigned long long>(stops),
              std::string(reflex::to_string(controller.state())).c_str());
  return truth.contacts == 0 ? 0 : 3;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse_args(argc, argv));
  } catch (const UsageError& e) {
    std::cerr << "host_loop: " << e.message << "\n";
    return 1;
  } catch (const reflex::Error& e) {
    std::cerr << "host_loop: " << e.status_name() << ": " << e.message() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "host_loop: " << e.what() << "\n";
    return 1;
  }
}
