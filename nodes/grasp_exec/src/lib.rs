//! grasp_exec library: the trial's plain parts, tested without DDS. `track` re-finds the grasp patch with
//! SIFT; `trial` holds the record every trial ends with and the grasp checks; the node (`main.rs`) runs the
//! state machine over DDS.
pub mod planning;
pub mod track;
pub mod trial;
