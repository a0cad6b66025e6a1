//! MJCF (MuJoCo XML) export of a scene. The MuJoCo backend compiles scenes through this.
