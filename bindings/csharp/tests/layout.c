/*
 * Prints the size and field offsets of every struct of reflex.h, as the C compiler lays them
 * out, one per line ("reflex_command 136", "reflex_command.t 0"); Tests.cs compares them
 * with Marshal.SizeOf / Marshal.OffsetOf of the C# declarations in Reflex.cs.
 */
#include <stddef.h>
#include <stdio.h>

#include "reflex.h"

#define SIZE(T) printf("%s %zu\n", #T, sizeof(T))
#define FIELD(T, f) printf("%s.%s %zu\n", #T, #f, offsetof(T, f))

int main(void) {
  SIZE(reflex_separation);
  FIELD(reflex_separation, valid);
  FIELD(reflex_separation, s_p);
  FIELD(reflex_separation, s_h);
  FIELD(reflex_separation, s_r);
  FIELD(reflex_separation, s_s);
  FIELD(reflex_separation, c);
  FIELD(reflex_separation, z_d);
  FIELD(reflex_separation, z_r);
  FIELD(reflex_separation, obstacle_speed);
  FIELD(reflex_separation, robot_speed);

  SIZE(reflex_command);
  FIELD(reflex_command, t);
  FIELD(reflex_command, state);
  FIELD(reflex_command, reason);
  FIELD(reflex_command, speed_scale);
  FIELD(reflex_command, target_scale);
  FIELD(reflex_command, stop);
  FIELD(reflex_command, new_path);
  FIELD(reflex_command, on_detour);
  FIELD(reflex_command, task_done);
  FIELD(reflex_command, min_distance);
  FIELD(reflex_command, separation);

  SIZE(reflex_event);
  FIELD(reflex_event, kind);
  FIELD(reflex_event, t);
  FIELD(reflex_event, from);
  FIELD(reflex_event, to);
  FIELD(reflex_event, reason);
  FIELD(reflex_event, min_distance);
  FIELD(reflex_event, speed_scale);
  FIELD(reflex_event, waypoint);
  FIELD(reflex_event, count);

  SIZE(reflex_engine_config);
  FIELD(reflex_engine_config, urdf_path);
  FIELD(reflex_engine_config, package_roots);
  FIELD(reflex_engine_config, package_root_count);
  FIELD(reflex_engine_config, base_to_world);
  FIELD(reflex_engine_config, padding);
  FIELD(reflex_engine_config, clearance);
  FIELD(reflex_engine_config, static_radius);
  FIELD(reflex_engine_config, static_method);
  FIELD(reflex_engine_config, srdf_path);

  SIZE(reflex_camera);
  FIELD(reflex_camera, width);
  FIELD(reflex_camera, height);
  FIELD(reflex_camera, fov_deg);
  FIELD(reflex_camera, fov_axis);
  FIELD(reflex_camera, fx);
  FIELD(reflex_camera, fy);
  FIELD(reflex_camera, cx);
  FIELD(reflex_camera, cy);
  FIELD(reflex_camera, depth_kind);
  FIELD(reflex_camera, min_range);
  FIELD(reflex_camera, max_range);
  FIELD(reflex_camera, camera_to_world);

  SIZE(reflex_report);
  FIELD(reflex_report, state);
  FIELD(reflex_report, min_distance);
  FIELD(reflex_report, link_index);
  FIELD(reflex_report, closest_on_link);
  FIELD(reflex_report, closest_obstacle);
  FIELD(reflex_report, points_generated);
  FIELD(reflex_report, after_robot_filter);
  FIELD(reflex_report, after_static_filter);
  FIELD(reflex_report, obstacle_points);
  FIELD(reflex_report, clusters);
  FIELD(reflex_report, seconds);

  SIZE(reflex_session_status);
  FIELD(reflex_session_status, time);
  FIELD(reflex_session_status, step);
  FIELD(reflex_session_status, state);
  FIELD(reflex_session_status, min_distance);
  FIELD(reflex_session_status, true_min_distance);
  FIELD(reflex_session_status, contacts);
  FIELD(reflex_session_status, done);

  SIZE(reflex_sim_options);
  FIELD(reflex_sim_options, override_seed);
  FIELD(reflex_sim_options, seed);
  FIELD(reflex_sim_options, duration);
  FIELD(reflex_sim_options, camera_width);
  FIELD(reflex_sim_options, camera_height);
  FIELD(reflex_sim_options, max_camera_rate_hz);

  SIZE(reflex_sim_info);
  FIELD(reflex_sim_info, dof);
  FIELD(reflex_sim_info, camera_count);
  FIELD(reflex_sim_info, time_step);
  FIELD(reflex_sim_info, total_steps);
  FIELD(reflex_sim_info, seed);

  SIZE(reflex_ground_truth);
  FIELD(reflex_ground_truth, time);
  FIELD(reflex_ground_truth, step);
  FIELD(reflex_ground_truth, min_distance);
  FIELD(reflex_ground_truth, contacts);
  FIELD(reflex_ground_truth, done);
  return 0;
}
