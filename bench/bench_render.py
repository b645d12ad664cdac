"""Headless MuJoCo render throughput of the doctor's test scene (the floor under every camera)."""

from tsnvae_lite import gl

for size in (64, 128, 224):
    probe = gl.probe_render(size=size, frames=300)
    print(f"render_probe_{size}x{size}: {probe.frames_per_second:.0f} frames/s ({probe.backend})")
