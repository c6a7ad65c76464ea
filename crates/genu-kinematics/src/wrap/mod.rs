//! Wrapping of paths over ellipsoids, cylinders, spheres and tori (being written).
