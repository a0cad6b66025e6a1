//! Learners: PPO (MLP and GRU actor-critics), online DAgger, checkpoints.
