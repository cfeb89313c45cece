import os

# render_mode="human" opens a pygame window: use SDL's dummy video driver (no screen on CI).
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
