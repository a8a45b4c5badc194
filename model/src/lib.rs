//! Robot description and rigid-body dynamics.
