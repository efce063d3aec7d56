//! Pictures of a run: the colour map shared by every energy picture.

pub mod colour;
