"""Pictures of scenes: offscreen rendering (EGL on machines without a display), videos and
still strips, and the browser viewer (`hoic.render.view`)."""
