# Override for NVIDIA Jetson (L4T with the NVIDIA container runtime):
#
#   docker-compose -f docker/docker-compose.yml -f docker/docker-compose.jetson.yml up -d --build
#
# Builds the same Dockerfile natively for arm64 and runs the server with the
# NVIDIA runtime, which mounts the Jetson's GPU devices and L4T libraries so
# GPU renderer plugins can use them (today's plugins run on the CPU).
version: "3.9"

services:
  nerfvins-server:
    platform: linux/arm64
    runtime: nvidia
    environment:
      NVIDIA_VISIBLE_DEVICES: all
      NVIDIA_DRIVER_CAPABILITIES: all
    build:
      args:
        NERFVINS_JOBS: "4"    # Orin Nano / NX: limit parallel compiles to stay within memory
