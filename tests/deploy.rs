//! The deployment files (deploy/compose.yaml, deploy/haproxy.cfg, deploy/k8s/*.yaml) checked
//! against the service itself, since no container engine runs here: every `PTC_BRAKE__*`
//! variable names a key of config/default.toml and loads with its value, the ports agree with
//! the Dockerfile and `server.bind`, the probes and health checks point at routes of the
//! committed OpenAPI document (readiness at /readyz, liveness at /healthz), and the names that
//! tie the pieces together (Redis host, haproxy's servers, Service selector, HPA target) match.
#![forbid(unsafe_code)]

use ptc_brake::service::configuration::{Settings, DEFAULT_TOML};
use serde_yaml::Value;
use std::path::Path;

fn read(path: &str) -> String {
    let full = Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    std::fs::read_to_string(&full).unwrap_or_else(|e| panic!("{}: {e}", full.display()))
}

fn yaml_docs(path: &str) -> Vec<Value> {
    let text = read(path);
    serde_yaml::Deserializer::from_str(&text)
        .map(|d| serde::Deserialize::deserialize(d).unwrap_or_else(|e| panic!("{path}: {e}")))
        .filter(|v: &Value| !v.is_null())
        .collect()
}

fn get<'a>(v: &'a Value, path: &str) -> &'a Value {
    path.split('.').fold(v, |v, k| match k.parse::<usize>() {
        Ok(i) => &v[i],
        Err(_) => &v[k],
    })
}

fn text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => n.to_string(),
        Value::Bool(b) => b.to_string(),
        other => panic!("not a scalar: {other:?}"),
    }
}

/// Loads the service settings from the defaults with `vars` applied as the service applies
/// its environment, so an unknown key or a bad value fails here as it would at start-up.
fn settings_with(vars: &[(String, String)]) -> Settings {
    let mut b = config::Config::builder().add_source(config::File::from_str(DEFAULT_TOML, config::FileFormat::Toml));
    for (name, value) in vars {
        let key = name
            .strip_prefix("PTC_BRAKE__")
            .unwrap_or_else(|| panic!("{name}: not a PTC_BRAKE__ variable"))
            .split("__")
            .map(str::to_lowercase)
            .collect::<Vec<_>>()
            .join(".");
        b = b.set_override(key.as_str(), value.as_str()).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let s: Settings =
        b.build().and_then(|c| c.try_deserialize()).unwrap_or_else(|e| panic!("{vars:?} do not load: {e}"));
    s.validate().unwrap_or_else(|e| panic!("{vars:?}: {e}"));
    s
}

fn port_of(addr: &str) -> u16 {
    addr.rsplit(':').next().and_then(|p| p.parse().ok()).unwrap_or_else(|| panic!("no port in {addr}"))
}

/// `(host, port)` of a `redis://host:port/db` URL.
fn redis_host_port(url: &str) -> (String, u16) {
    let rest = url.strip_prefix("redis://").unwrap_or_else(|| panic!("{url}: not redis://"));
    let hostport = rest.split('/').next().unwrap_or_default();
    let (host, port) = hostport.rsplit_once(':').unwrap_or_else(|| panic!("{url}: no port"));
    (host.to_string(), port.parse().unwrap_or_else(|_| panic!("{url}: bad port")))
}

/// The port the image listens on: its `EXPOSE`, which must be its `server.bind` port too.
fn dockerfile_port() -> u16 {
    let d = read("Dockerfile");
    let expose: u16 = d
        .lines()
        .find_map(|l| l.trim().strip_prefix("EXPOSE "))
        .and_then(|p| p.trim().parse().ok())
        .expect("Dockerfile EXPOSE");
    let bind = d
        .split_whitespace()
        .find_map(|w| w.strip_prefix("PTC_BRAKE__SERVER__BIND="))
        .expect("Dockerfile sets PTC_BRAKE__SERVER__BIND");
    assert_eq!(port_of(bind), expose, "the Dockerfile's bind port is the port it exposes");
    expose
}

/// The paths of the committed OpenAPI document.
fn routes() -> Vec<String> {
    let doc: serde_json::Value = serde_json::from_str(&read("openapi/openapi.json")).expect("openapi.json");
    doc["paths"].as_object().expect("paths").keys().cloned().collect()
}

fn assert_route(path: &str, expected: &str) {
    assert_eq!(path, expected);
    assert!(routes().iter().any(|r| r == path), "{path} is not a route of openapi/openapi.json");
}

/// The port part of a health-check URL in a command such as `curl -fsS http://127.0.0.1:8080/healthz`.
fn url_in(words: &[String]) -> (u16, String) {
    let url = words.iter().find_map(|w| w.strip_prefix("http://")).expect("a URL in the health check");
    let (hostport, path) = url.split_once('/').expect("a path in the URL");
    (port_of(hostport), format!("/{path}"))
}

#[test]
fn compose_runs_replicas_behind_haproxy_with_a_shared_redis() {
    let port = dockerfile_port();
    let docs = yaml_docs("deploy/compose.yaml");
    let services = &docs[0]["services"];
    let app = &services["ptc-brake"];
    assert!(get(app, "deploy.replicas").as_u64().unwrap_or(0) >= 2, "two or more replicas");
    let env: Vec<(String, String)> = app["environment"]
        .as_mapping()
        .expect("environment as a mapping")
        .iter()
        .map(|(k, v)| (text(k), text(v)))
        .collect();
    let s = settings_with(&env);
    assert_eq!(port_of(&s.server.bind), port, "replicas listen on the image's port");
    let (host, redis_port) = redis_host_port(&s.cache.redis_url);
    assert!(services[host.as_str()].is_mapping(), "cache.redis_url names the compose service {host}");
    let redis_expose: Vec<String> =
        services[host.as_str()]["expose"].as_sequence().expect("redis expose").iter().map(text).collect();
    assert!(redis_expose.contains(&redis_port.to_string()), "Redis exposes {redis_port}");
    let check: Vec<String> = app["healthcheck"]["test"].as_sequence().expect("healthcheck").iter().map(text).collect();
    let (check_port, check_path) = url_in(&check);
    assert_eq!(check_port, port);
    assert_route(&check_path, "/healthz");
    // Longer than the service's own drain.
    let grace = text(&app["stop_grace_period"]);
    let grace_s: f64 = grace.trim_end_matches('s').parse().expect("stop_grace_period in s");
    assert!(grace_s > s.server.shutdown_grace_s, "{grace} <= server.shutdown_grace_s");

    let lb = &services["haproxy"];
    let mounted = lb["volumes"].as_sequence().expect("haproxy volumes").iter().map(text).collect::<Vec<_>>();
    assert!(mounted.iter().any(|m| m.starts_with("./haproxy.cfg:")), "deploy/haproxy.cfg is mounted");
    let published = text(&lb["ports"][0]);
    let lb_port = port_of(&published);

    let cfg = read("deploy/haproxy.cfg");
    let lines: Vec<Vec<&str>> = cfg
        .lines()
        .map(|l| l.split('#').next().unwrap_or_default().split_whitespace().collect::<Vec<_>>())
        .filter(|w| !w.is_empty())
        .collect();
    let bind = lines.iter().find(|w| w[0] == "bind").expect("haproxy bind");
    assert_eq!(port_of(bind[1]), lb_port, "haproxy listens on the port compose publishes");
    let chk = lines.iter().find(|w| w.starts_with(&["option", "httpchk"])).expect("option httpchk");
    assert_route(chk[3], "/readyz");
    let servers: Vec<&Vec<&str>> = lines.iter().filter(|w| w[0] == "server" || w[0] == "server-template").collect();
    assert!(!servers.is_empty(), "haproxy has servers");
    for w in servers {
        let addr = if w[0] == "server-template" {
            let slots: u64 = w[2].parse().expect("server-template slots");
            assert!(slots >= get(app, "deploy.replicas").as_u64().unwrap_or(0), "a slot per replica");
            w[3]
        } else {
            w[2]
        };
        let (host, p) = addr.rsplit_once(':').expect("host:port");
        assert!(services[host].is_mapping(), "haproxy server {host} is a compose service");
        assert_eq!(p.parse::<u16>().ok(), Some(port), "haproxy reaches replicas on their port");
        assert!(w.contains(&"check"), "{w:?} is health-checked");
    }
    // haproxy's own parser, where it is installed (it is on the development machine).
    match std::process::Command::new("haproxy")
        .args(["-c", "-q", "-f"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/haproxy.cfg"))
        .output()
    {
        Ok(out) => assert!(out.status.success(), "haproxy -c: {}", String::from_utf8_lossy(&out.stderr)),
        Err(e) => eprintln!("haproxy not run ({e}); only the hand checks above apply"),
    }
}

#[test]
fn kubernetes_deployment_probes_service_and_autoscaler_agree() {
    let port = dockerfile_port();
    let mut docs = yaml_docs("deploy/k8s/ptc-brake.yaml");
    docs.extend(yaml_docs("deploy/k8s/redis.yaml"));
    let find = |kind: &str, name: &str| {
        docs.iter()
            .find(|d| d["kind"] == kind && d["metadata"]["name"] == name)
            .unwrap_or_else(|| panic!("no {kind} {name}"))
    };
    let deploy = find("Deployment", "ptc-brake");
    let labels = &deploy["spec"]["template"]["metadata"]["labels"];
    assert_eq!(&deploy["spec"]["selector"]["matchLabels"], labels);
    let c = &deploy["spec"]["template"]["spec"]["containers"][0];
    let env: Vec<(String, String)> =
        c["env"].as_sequence().expect("env").iter().map(|e| (text(&e["name"]), text(&e["value"]))).collect();
    let s = settings_with(&env);
    let container_port = c["ports"][0]["containerPort"].as_u64().expect("containerPort");
    assert_eq!(u64::from(port_of(&s.server.bind)), container_port);
    assert_eq!(container_port, u64::from(port), "the container port is the image's");
    let port_name = text(&c["ports"][0]["name"]);
    for (probe, path) in [("readinessProbe", "/readyz"), ("livenessProbe", "/healthz")] {
        let http = &c[probe]["httpGet"];
        assert_route(&text(&http["path"]), path);
        let p = text(&http["port"]);
        assert!(p == port_name || p == container_port.to_string(), "{probe} port {p}");
    }
    let grace = deploy["spec"]["template"]["spec"]["terminationGracePeriodSeconds"].as_f64().expect("grace");
    assert!(grace > s.server.shutdown_grace_s, "terminationGracePeriodSeconds covers the drain");

    let svc = find("Service", "ptc-brake");
    assert_eq!(&svc["spec"]["selector"], labels, "the Service selects the Deployment's pods");
    let target = text(&svc["spec"]["ports"][0]["targetPort"]);
    assert!(target == port_name || target == container_port.to_string(), "targetPort {target}");

    let hpa = find("HorizontalPodAutoscaler", "ptc-brake");
    assert_eq!(hpa["spec"]["scaleTargetRef"]["kind"], "Deployment");
    assert_eq!(hpa["spec"]["scaleTargetRef"]["name"], deploy["metadata"]["name"]);
    assert!(hpa["spec"]["minReplicas"].as_u64().unwrap_or(0) >= 2);
    assert!(hpa["spec"]["maxReplicas"].as_u64() >= hpa["spec"]["minReplicas"].as_u64());
    // CPU utilisation needs a CPU request to be measured against.
    assert!(!c["resources"]["requests"]["cpu"].is_null());
    // The pool has as many threads as CPUs requested.
    assert_eq!(text(&c["resources"]["requests"]["cpu"]), s.pool.threads.to_string());

    let (host, redis_port) = redis_host_port(&s.cache.redis_url);
    let redis_svc = find("Service", &host);
    assert_eq!(redis_svc["spec"]["ports"][0]["port"].as_u64(), Some(u64::from(redis_port)));
    let redis = find("Deployment", &host);
    assert_eq!(&redis_svc["spec"]["selector"], &redis["spec"]["template"]["metadata"]["labels"]);
    assert_eq!(
        text(&redis_svc["spec"]["ports"][0]["targetPort"]),
        text(&redis["spec"]["template"]["spec"]["containers"][0]["ports"][0]["name"])
    );
}

#[test]
fn a_misspelled_variable_would_fail_the_check() {
    // The check above is only worth something if a wrong key or value is caught.
    let bad = std::panic::catch_unwind(|| settings_with(&[("PTC_BRAKE__CACHE__REDIS_ULR".into(), "x".into())]));
    assert!(bad.is_err(), "an unknown key loads");
    let bad = std::panic::catch_unwind(|| settings_with(&[("PTC_BRAKE__CACHE__REDIS_URL".into(), "http://x".into())]));
    assert!(bad.is_err(), "a non-redis URL loads");
    let good = settings_with(&[("PTC_BRAKE__CACHE__REDIS_TIMEOUT_MS".into(), "250".into())]);
    assert_eq!(good.cache.redis_timeout_ms, 250);
}
