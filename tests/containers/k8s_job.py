"""Runs one pod of a Kubernetes Job manifest in podman, as the kubelet would.

scripts/test-containers uses it to run docker/k8s/campaign-job.yaml's and
merge-job.yaml's shell scripts in the image they ship in: the container's
`command` + `args` (Kubernetes' command replaces the image's entrypoint), its
`env` (overridable), the pod's `runAsUser`, and each volumeMount's volume
bound to a host folder. An Indexed Job's pod gets JOB_COMPLETION_INDEX.

    python3 k8s_job.py MANIFEST --image IMAGE --volume results=/host/dir \
        [--index K] [--env NAME=VALUE ...]

Exits with the container's exit status.
"""

import argparse
import subprocess
import sys

import yaml


def pod_spec(path):
    docs = [d for d in yaml.safe_load_all(open(path)) if d]
    jobs = [d for d in docs if d.get("kind") == "Job"]
    if len(jobs) != 1:
        sys.exit(f"{path}: expected one Job, found {len(jobs)}")
    job = jobs[0]
    spec = job["spec"]["template"]["spec"]
    if len(spec["containers"]) != 1:
        sys.exit(f"{path}: expected one container")
    return job, spec, spec["containers"][0]


def podman_argv(args):
    job, spec, c = pod_spec(args.manifest)
    env = {e["name"]: str(e["value"]) for e in c.get("env", [])}
    for item in args.env:
        name, _, value = item.partition("=")
        if name not in env:
            sys.exit(f"{args.manifest}: the container sets no {name} to override")
        env[name] = value
    indexed = job["spec"].get("completionMode") == "Indexed"
    if indexed:
        if args.index is None:
            sys.exit(f"{args.manifest}: an Indexed Job's pod needs --index")
        env["JOB_COMPLETION_INDEX"] = str(args.index)
    binds = dict(v.split("=", 1) for v in args.volume)
    argv = ["podman", "run", "--rm", "--network", "none"]
    user = spec.get("securityContext", {}).get("runAsUser")
    if user is not None:
        argv += ["--user", str(user)]
    for m in c.get("volumeMounts", []):
        if m["name"] not in binds:
            sys.exit(f"{args.manifest}: volume {m['name']} needs --volume {m['name']}=HOST_DIR")
        argv += ["-v", f"{binds[m['name']]}:{m['mountPath']}"]
    for name, value in env.items():
        argv += ["-e", f"{name}={value}"]
    command = c.get("command")
    if command:
        argv += ["--entrypoint", command[0]]
    argv.append(args.image)
    argv += (command or [])[1:] + c.get("args", [])
    return argv


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("manifest")
    p.add_argument("--image", required=True)
    p.add_argument("--index", type=int)
    p.add_argument("--volume", action="append", default=[], metavar="NAME=HOST_DIR")
    p.add_argument("--env", action="append", default=[], metavar="NAME=VALUE")
    args = p.parse_args()
    sys.exit(subprocess.run(podman_argv(args)).returncode)


if __name__ == "__main__":
    main()
