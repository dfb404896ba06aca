//! `plume_graph`: prints the graph's topics (name, type, QoS), services (name, type) and QoS
//! presets as JSON, from `plume_runtime::names` and `plume_runtime::qos`, and the autopilots' mode
//! names with their handover modes (`mavlink_wire::modes::AUTOPILOTS`) — the one source the
//! Python ground station and the launch scripts read (`python/plumetrack_ros/graph.json` is this output, checked by
//! tests/python/test_ground_station.py).
//!
//!     plume_graph > python/plumetrack_ros/graph.json
use mavlink_wire::modes::AUTOPILOTS;
use plume_runtime::names::{SERVICES, TOPICS};
use plume_runtime::qos::{Durability, History, QosProfile, Reliability, PRESETS};
use serde_json::{json, Map, Value};

fn qos_json(q: &QosProfile) -> Value {
    let depth = match q.history {
        History::KeepLast { depth } => Value::from(depth),
        History::KeepAll => Value::Null,
    };
    json!({
        "reliability": match q.reliability { Reliability::BestEffort => "best_effort", Reliability::Reliable { .. } => "reliable" },
        "durability": match q.durability { Durability::Volatile => "volatile", Durability::TransientLocal => "transient_local" },
        "history": match q.history { History::KeepLast { .. } => "keep_last", History::KeepAll => "keep_all" },
        "depth": depth,
        "lifespan_s": q.lifespan.map(|d| d.as_secs_f64()),
    })
}

fn main() {
    let preset_of = |q: &QosProfile| PRESETS.iter().find(|(_, p)| p == q).map(|(n, _)| *n);
    let mut topics = Map::new();
    for (id, t) in TOPICS {
        let preset = preset_of(&t.qos).unwrap_or_else(|| panic!("{id}: its QoS is none of the presets"));
        topics.insert(id.to_owned(), json!({"name": t.name, "type": t.type_name, "qos": preset}));
    }
    let services: Map<String, Value> = SERVICES.iter().map(|(id, s)| (id.to_string(), json!({"name": s.name, "type": s.type_name}))).collect();
    let qos: Map<String, Value> = PRESETS.iter().map(|(n, q)| (n.to_string(), qos_json(q))).collect();
    let autopilots: Map<String, Value> = AUTOPILOTS
        .iter()
        .map(|a| (a.name.to_owned(), json!({"hold": a.hold, "handover": a.handover, "modes": a.modes.iter().map(|(_, n)| *n).collect::<Vec<_>>()})))
        .collect();
    let out = json!({"qos": qos, "topics": topics, "services": services, "autopilots": autopilots});
    println!("{}", serde_json::to_string_pretty(&out).expect("JSON of plain values"));
}
