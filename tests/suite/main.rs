//! padgrip's integration tests, one module per area, built as one test
//! binary (`cargo test --release`; one area: `cargo test --release --test
//! suite AREA::`, e.g. `sim_contact::`). One binary links the library once
//! instead of once per file, which is most of the test build's time.

mod support;

mod bad_input;
mod contact_cli;
mod contact_grasp;
mod contact_minimum;
mod contact_surface;
mod control_loops;
mod control_tracking;
mod docs_fields;
mod exec_faults;
mod exec_nao;
mod exec_sim;
mod fuzz;
mod io_files;
mod nao_target;
mod plan_cli;
mod plan_collocation;
mod plan_mcap;
mod plan_nullspace;
mod plan_planner;
mod plot;
mod robot_cli;
mod robot_collision;
mod robot_kinematics;
mod robot_reference;
mod sensing_calibration;
mod sensing_cli;
mod sensing_model;
mod sensing_user_pads;
mod sensing_user_pads_cli;
mod sensing_wire;
mod sim_contact;
mod sim_mount;
mod sim_scene;
mod sim_serve;
