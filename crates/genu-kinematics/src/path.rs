//! Muscle and ligament paths (being written).
