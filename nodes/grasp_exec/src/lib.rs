//! grasp_exec library: the trial's parts, tested without DDS. `machine` is the state machine behind the
//! small `Robot` trait; `planning` chooses among the planner's grasps and sets the grip heights; `select` ranks the objects of a
//! cluttered view easiest first; `track`
//! re-finds the grasp patch with SIFT; `trial` holds the record every trial ends with and the grasp checks.
//! `config` is the node's typed parameters. The node (`main.rs`) implements `Robot` over DDS and serves the Trial action.
pub mod config;
pub mod machine;
pub mod planning;
pub mod select;
pub mod track;
pub mod trial;
