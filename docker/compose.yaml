# The node suite as three containers (what launch/suite.launch.py starts in one):
# dynamics publishing /clock, the estimator on simulation time, and the recorder
# writing its bag to a mounted directory.
#
#   docker compose -f docker/compose.yaml up --build        (docker-compose v1 too)
#   ROS_DOMAIN_ID=23 PARAMS=/opt/nutation-sim/ros_ws/src/nutation_sim/config/fig3.yaml \
#     docker compose -f docker/compose.yaml up
#   NUTATION_DATA=/tmp/bags docker compose -f docker/compose.yaml up      (bag goes there)
#
# All three use the host's network and IPC namespace: DDS discovery then works as
# between processes on one machine, and Fast DDS, which sees one host, can use its
# shared-memory transport (without a shared /dev/shm it would discover the other
# containers but receive nothing from them). One ROS_DOMAIN_ID for all; with
# ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (the default here) they talk only to
# this machine; set SUBNET to reach nodes elsewhere.
#
# Build arguments (see docker/Dockerfile): BASE_IMAGE (default debian:bookworm-slim),
# ROS (kilted or jazzy), CA_BUNDLE (a PEM in docker/ca/ for a TLS-intercepting proxy).

x-node: &node
  image: nutation-sim:${ROS:-kilted}
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      BASE_IMAGE: ${BASE_IMAGE:-debian:bookworm-slim}
      ROS: ${ROS:-kilted}
      CA_BUNDLE: ${CA_BUNDLE:-}
  network_mode: host
  ipc: host
  init: true
  environment:
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-42}
    ROS_AUTOMATIC_DISCOVERY_RANGE: ${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
    PYTHONUNBUFFERED: "1"

services:
  dynamics:
    <<: *node
    command:
      - dynamics
      - --ros-args
      - --params-file
      - ${PARAMS:-/opt/nutation-sim/ros_ws/src/nutation_sim/config/spin_table.yaml}
      - -p
      - clock_mode:=publish
      - -p
      - time_scale:=${TIME_SCALE:-1.0}

  estimator:
    <<: *node
    depends_on: [dynamics]
    command:
      - estimator
      - --ros-args
      - --params-file
      - ${PARAMS:-/opt/nutation-sim/ros_ws/src/nutation_sim/config/spin_table.yaml}
      - -p
      - use_sim_time:=true

  recorder:
    <<: *node
    depends_on: [dynamics]
    volumes:
      - ${NUTATION_DATA:-../out/compose}:/data
    command:
      - recorder
      - --ros-args
      - --params-file
      - ${PARAMS:-/opt/nutation-sim/ros_ws/src/nutation_sim/config/spin_table.yaml}
      - -p
      - use_sim_time:=true
      - -p
      - output:=/data/${BAG:-nutation_run}
