//! Object sets: EGAD-like procedural shapes, daily objects, user mesh folders.
