# The class image for JupyterHub (Zero to JupyterHub's singleuser.image): the kit's environment for every
# student, and each student's own copy of the kit in their home. Build it from the kit's root:
#   docker build -f hub/Dockerfile -t tsnvae-lite-class .
#   docker build -f hub/Dockerfile --build-arg PREPARE=1 -t tsnvae-lite-class .   # lesson runs inside (see LECTURERS.md)
FROM python:3.11-slim-bookworm

# The single-user server must match the major version of the hub it joins (the chart's; the local hub of
# hub/jupyterhub_config.py pins its own in hub/requirements.txt).
ARG JUPYTERHUB_VERSION=5.4.3
ARG PREPARE=0

# The Debian packages .ci/run installs, less Chromium (only the tests need it): make, EGL through Mesa, OSMesa.
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends make libegl1 libgl1-mesa-dri libosmesa6 \
    && rm -rf /var/lib/apt/lists/*

COPY . /opt/tsnvae-lite
WORKDIR /opt/tsnvae-lite
RUN python -m venv /opt/venv \
    && /opt/venv/bin/pip install --no-cache-dir -r environment.txt "jupyterhub==${JUPYTERHUB_VERSION}" \
    && /opt/venv/bin/python -m ipykernel install --sys-prefix --name tsnvae-lite --display-name "Python (tsnvae-lite)"
ENV PATH=/opt/venv/bin:$PATH

# The students' copy: the handout and, with PREPARE=1, every run the lessons reuse (so no lesson trains).
RUN if [ "$PREPARE" = 1 ]; then python -m tsnvae_lite lessons prepare --quiet; fi \
    && python -m tsnvae_lite release --out /opt/handout \
    && mkdir -p /opt/handout/runs/lessons \
    && if [ -d runs/lessons ]; then cp -r runs/lessons/. /opt/handout/runs/lessons/; fi

# Zero to JupyterHub runs the server as jovyan (uid 1000) with a volume at /home/jovyan. The kernels import
# the student's own copy (PYTHONPATH comes before the image's install), so their runs and edits stay theirs.
RUN useradd --create-home --uid 1000 --shell /bin/bash jovyan
USER jovyan
ENV HOME=/home/jovyan PYTHONPATH=/home/jovyan/tsnvae-lite
WORKDIR /home/jovyan
ENTRYPOINT ["/opt/tsnvae-lite/hub/start.sh"]
CMD ["jupyterhub-singleuser"]
