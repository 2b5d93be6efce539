#!/usr/bin/env python3
"""Renders deploy/k8s with `kubectl kustomize` and checks the invariants that tie the manifests
to the server: the container ports are the ports of the ConfigMap's server config, the probes
ask the endpoints the server serves (/healthz, /readyz) on its metrics port, the Prometheus
annotations name that port, the Service is headless and names the control (TCP) and data (UDP)
ports, the PodDisruptionBudget and the autoscaler select / target the Deployment, the drain fits
in the grace period. With --morphd, the config also passes `morphd serve --check`.
Usage: check_k8s.py --kubectl kubectl --dir deploy/k8s [--morphd build/bin/morphd]
Prints one line per failed check and exits 1; "k8s manifests ok" and 0 when all hold."""
import argparse
import os
import re
import subprocess
import sys
import tempfile

import yaml

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
    return cond


def config_field(text, name, default=None):
    """A top-level scalar field of a text proto (comments stripped)."""
    depth = 0
    for line in text.splitlines():
        line = re.sub(r'#.*', '', line)
        m = re.match(r'\s*(\w+)\s*:\s*("([^"]*)"|[^\s{]+)', line)
        if depth == 0 and m and m.group(1) == name:
            return m.group(3) if m.group(3) is not None else m.group(2)
        depth += line.count('{') - line.count('}')
    return default


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--kubectl', required=True)
    ap.add_argument('--dir', required=True)
    ap.add_argument('--morphd')
    a = ap.parse_args()
    r = subprocess.run([a.kubectl, 'kustomize', a.dir], capture_output=True, text=True)
    if r.returncode != 0:
        print(f'kubectl kustomize {a.dir} failed: {r.stderr.strip()}')
        return 1
    docs = [d for d in yaml.safe_load_all(r.stdout) if d]
    by_kind = {}
    for d in docs:
        by_kind.setdefault(d['kind'], []).append(d)
    for kind in ('Deployment', 'Service', 'ConfigMap', 'Secret', 'PodDisruptionBudget',
                 'HorizontalPodAutoscaler'):
        check(len(by_kind.get(kind, [])) == 1, f'expected one {kind}, got {len(by_kind.get(kind, []))}')
    if failures:
        print('\n'.join(failures))
        return 1
    dep, svc, cm = by_kind['Deployment'][0], by_kind['Service'][0], by_kind['ConfigMap'][0]
    pdb, hpa = by_kind['PodDisruptionBudget'][0], by_kind['HorizontalPodAutoscaler'][0]
    secret = by_kind['Secret'][0]

    # The server config in the ConfigMap, and the ports it binds
    conf = cm['data'].get('server.txtpb')
    if not check(conf is not None, 'ConfigMap has no server.txtpb'):
        print('\n'.join(failures))
        return 1
    defaults = {'tcp_port': 7800, 'udp_port': 7801, 'metrics_port': 7802, 'drain_timeout_ms': 5000}
    cfg = {k: int(config_field(conf, k, v)) for k, v in defaults.items()}
    check(cfg['metrics_port'] > 0, f'metrics_port {cfg["metrics_port"]}: the probes need it on a fixed port')

    pod = dep['spec']['template']
    containers = pod['spec']['containers']
    check(len(containers) == 1, f'expected one container, got {len(containers)}')
    c = containers[0]
    ports = {p['name']: p for p in c.get('ports', [])}
    for name, field, proto in (('control', 'tcp_port', 'TCP'), ('data', 'udp_port', 'UDP'),
                               ('metrics', 'metrics_port', 'TCP')):
        p = ports.get(name)
        if check(p is not None, f'container has no port named {name}'):
            check(p['containerPort'] == cfg[field],
                  f'container port {name} {p["containerPort"]} != config {field} {cfg[field]}')
            check(p.get('protocol', 'TCP') == proto, f'container port {name} is {p.get("protocol")}, not {proto}')

    def probe_port(pr):
        port = pr['httpGet']['port']
        return ports[port]['containerPort'] if isinstance(port, str) and port in ports else port

    for kind, path in (('livenessProbe', '/healthz'), ('readinessProbe', '/readyz')):
        pr = c.get(kind)
        if check(pr is not None and 'httpGet' in pr, f'{kind} missing or not httpGet'):
            check(pr['httpGet'].get('path') == path, f'{kind} path {pr["httpGet"].get("path")} != {path}')
            check(probe_port(pr) == cfg['metrics_port'],
                  f'{kind} port {pr["httpGet"]["port"]} is not metrics_port {cfg["metrics_port"]}')

    ann = pod['metadata'].get('annotations', {})
    check(ann.get('prometheus.io/scrape') == 'true', 'prometheus.io/scrape is not "true"')
    check(ann.get('prometheus.io/port') == str(cfg['metrics_port']),
          f'prometheus.io/port {ann.get("prometheus.io/port")} != metrics_port {cfg["metrics_port"]}')
    check(ann.get('prometheus.io/path') == '/metrics', 'prometheus.io/path is not /metrics')

    # The config file the container reads is the ConfigMap's
    arg_conf = c['args'][c['args'].index('--config') + 1] if '--config' in c.get('args', []) else None
    mounts = {m['mountPath']: m for m in c.get('volumeMounts', [])}
    vols = {v['name']: v for v in pod['spec'].get('volumes', [])}
    m = mounts.get(arg_conf)
    if check(m is not None, f'--config {arg_conf} is not a mounted file'):
        v = vols.get(m['name'], {})
        check(v.get('configMap', {}).get('name') == cm['metadata']['name'] and m.get('subPath') == 'server.txtpb',
              f'--config {arg_conf} is not the ConfigMap {cm["metadata"]["name"]} server.txtpb')
    for f in ('ca_file', 'cert_file', 'key_file', 'crl_file', 'fleet_secret_file'):
        mm = re.search(f + r'\s*:\s*"([^"]*)"', conf)
        if mm and mm.group(1):
            d, base = os.path.split(mm.group(1))
            mt = mounts.get(d)
            ok = mt is not None and vols.get(mt['name'], {}).get('secret', {}).get('secretName') == \
                secret['metadata']['name'] and base in secret.get('stringData', secret.get('data', {}))
            check(ok, f'tls.{f} {mm.group(1)} is not a key of the mounted Secret {secret["metadata"]["name"]}')

    # The image runs morphd-server (deploy/Containerfile), which takes serve's flags, not a verb
    with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'deploy', 'Containerfile')) as f:
        cf = f.read()
    ep = re.search(r'ENTRYPOINT \["([^"]+)"\]', cf)
    if check(ep is not None, 'deploy/Containerfile has no ENTRYPOINT'):
        check(ep.group(1).endswith('/morphd-server') and '--target morphd-server' in cf,
              f'deploy/Containerfile does not build and run morphd-server (ENTRYPOINT {ep.group(1)})')
        check(bool(c.get('args')) and c['args'][0].startswith('--'),
              f'container args {c.get("args")} must be morphd-server flags (no verb)')

    # Drain within the grace period (plus 1.5 s of goodbyes)
    grace = pod['spec'].get('terminationGracePeriodSeconds', 30)
    check(cfg['drain_timeout_ms'] / 1000.0 + 1.5 < grace,
          f'drain_timeout_ms {cfg["drain_timeout_ms"]} + 1.5 s does not fit terminationGracePeriodSeconds {grace}')
    res = c.get('resources', {})
    check('cpu' in res.get('requests', {}), 'no CPU request')

    # Headless Service with both ports, selecting the pods
    spec = svc['spec']
    check(spec.get('clusterIP') == 'None', f'Service clusterIP {spec.get("clusterIP")!r}: not headless')
    sp = {p['name']: p for p in spec.get('ports', [])}
    for name, field, proto in (('control', 'tcp_port', 'TCP'), ('data', 'udp_port', 'UDP')):
        p = sp.get(name)
        if check(p is not None, f'Service has no port named {name}'):
            check(p['port'] == cfg[field], f'Service port {name} {p["port"]} != config {field} {cfg[field]}')
            check(p.get('protocol', 'TCP') == proto, f'Service port {name} is {p.get("protocol")}, not {proto}')
            check(p.get('targetPort') in (name, cfg[field]), f'Service port {name} targets {p.get("targetPort")}')
    labels = pod['metadata'].get('labels', {})
    sel = spec.get('selector', {})
    check(sel and all(labels.get(k) == v for k, v in sel.items()), f'Service selector {sel} misses the pods {labels}')
    psel = pdb['spec'].get('selector', {}).get('matchLabels', {})
    check(psel and all(labels.get(k) == v for k, v in psel.items()), f'PDB selector {psel} misses the pods')
    check(hpa['spec']['scaleTargetRef']['name'] == dep['metadata']['name'], 'HPA does not target the Deployment')
    hm = [m for m in hpa['spec'].get('metrics', []) if m.get('type') == 'Pods']
    check(hm and hm[0]['pods']['metric']['name'].startswith('morphd_'),
          'HPA does not scale on one of the server\'s own metrics (morphd_*)')
    if hm:
        name = hm[0]['pods']['metric']['name']
        with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'server', 'metrics.cc')) as f:
            check(f'"{name}"' in f.read(), f'HPA metric {name} is not one the server renders (server/metrics.cc)')

    if a.morphd:
        with tempfile.NamedTemporaryFile('w', suffix='.txtpb', delete=False) as f:
            f.write(conf)
        r = subprocess.run([a.morphd, 'serve', '--config', f.name, '--check'], capture_output=True, text=True)
        os.unlink(f.name)
        check(r.returncode == 0 and 'config ok' in r.stdout,
              f'morphd serve --check refuses the ConfigMap config: {r.stderr.strip()}')
    if failures:
        print('\n'.join(failures))
        return 1
    print(f'k8s manifests ok: {len(docs)} objects; ports tcp {cfg["tcp_port"]} udp {cfg["udp_port"]} '
          f'metrics {cfg["metrics_port"]}; probes /healthz /readyz; headless Service')
    return 0


if __name__ == '__main__':
    sys.exit(main())
