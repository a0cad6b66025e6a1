//! Gymnasium Pendulum-v1 dynamics as a batched `VecEnv`: the quick proof that learners learn.
