//! A MAVLink-only SITL: the simulated multirotor and autopilot on a UDP port of 127.0.0.1, no DDS,
//! no plume. Point a GCS or companion at it (`udpout:127.0.0.1:PORT` in pymavlink / MAVProxy,
//! `udp://:0@127.0.0.1:PORT` in MAVROS): it answers whoever speaks.
//!
//! ```text
//! cargo run --release -p plume_sim --example mavlink_sitl -- --port 14555 --flavour ardupilot \
//!     --home 44.7275,-93.0975,290 --start 0,0,0,1.5708
//! ```
//!
//! | option | default | meaning |
//! |---|---|---|
//! | `--port P` | 14555 | UDP port to bind on 127.0.0.1 (0: any free one, printed) |
//! | `--flavour F` | ardupilot | `ardupilot` or `px4` |
//! | `--home LAT,LON,ALT` | UMore Park, 290 m | home, degrees and m AMSL |
//! | `--start X,Y,Z,YAW` | 0,0,0,0 | ENU m from home and ENU heading rad; Z > 0 starts hovering (armed, GUIDED / AUTO.LOITER) |
//! | `--remote HOST:PORT` | none | also send to this loopback address from the start (`udpout`) |
//! | `--guided-timeout S` | 3 | ArduCopter GUID_TIMEOUT |
//! | `--duration S` | forever | exit after S seconds |
//!
//! Prints `mavlink_sitl: listening on 127.0.0.1:PORT` once the socket is bound; logs the
//! autopilot's events to stderr. Runs at 100 Hz wall time until killed.

use std::io::Write;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use log::LevelFilter;
use plume_runtime::clock::Clock;
use plume_sim::autopilot::{Autopilot, AutopilotParams, Flavour};
use plume_sim::geo::Home;
use plume_sim::mavlink_link::MavlinkLink;
use plume_sim::vehicle::{Vehicle, VehicleParams};

/// Simulation step, s: the vehicle model and autopilot tick at 100 Hz.
const DT_S: f64 = 0.01;
/// Link counters are logged this often.
const STATS_EVERY_S: f64 = 30.0;

struct Args {
    port: u16,
    flavour: Flavour,
    home: Home,
    start: [f64; 4],
    remote: Option<SocketAddr>,
    guided_timeout_s: f64,
    duration_s: Option<f64>,
}

fn numbers<const N: usize>(what: &str, s: &str) -> Result<[f64; N]> {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().with_context(|| format!("{what}: {s:?}"))?;
    v.try_into().map_err(|v: Vec<f64>| anyhow!("{what}: expected {N} comma-separated numbers, got {}", v.len()))
}

fn parse_args() -> Result<Args> {
    let mut a = Args {
        port: 14555,
        flavour: Flavour::Ardupilot,
        home: Home::default(),
        start: [0.0; 4],
        remote: None,
        guided_timeout_s: AutopilotParams::default().guided_timeout_s,
        duration_s: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().with_context(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--port" => a.port = value()?.parse().context("--port")?,
            "--flavour" | "--flavor" => {
                a.flavour = match value()?.as_str() {
                    "ardupilot" => Flavour::Ardupilot,
                    "px4" => Flavour::Px4,
                    other => bail!("--flavour must be ardupilot or px4, got {other:?}"),
                }
            }
            "--home" => {
                let [lat, lon, alt] = numbers::<3>("--home", &value()?)?;
                a.home = Home { latitude_deg: lat, longitude_deg: lon, altitude_m: alt };
            }
            "--start" => a.start = numbers::<4>("--start", &value()?)?,
            "--remote" => a.remote = Some(value()?.parse().context("--remote HOST:PORT")?),
            "--guided-timeout" => a.guided_timeout_s = value()?.parse().context("--guided-timeout")?,
            "--duration" => a.duration_s = Some(value()?.parse().context("--duration")?),
            "-h" | "--help" => {
                println!("usage: mavlink_sitl [--port P] [--flavour ardupilot|px4] [--home LAT,LON,ALT] [--start X,Y,Z,YAW] [--remote HOST:PORT] [--guided-timeout S] [--duration S]");
                std::process::exit(0);
            }
            other => bail!("unknown option {other:?} (try --help)"),
        }
    }
    if !a.start.iter().all(|x| x.is_finite()) {
        bail!("--start must be finite numbers");
    }
    Ok(a)
}

fn main() -> Result<()> {
    let args = parse_args()?;
    plume_runtime::logging::init("mavlink_sitl", LevelFilter::Info, true, Clock::wall());
    let params = AutopilotParams { flavour: args.flavour, guided_timeout_s: args.guided_timeout_s, ..Default::default() };
    let mut ap = Autopilot::new(&params, &args.home).map_err(|e| anyhow!(e))?;
    let [x, y, z, yaw] = args.start;
    let mut vehicle = Vehicle::new(&VehicleParams::default(), [x, y, z], yaw);
    let mut link = MavlinkLink::bind(SocketAddr::from(([127, 0, 0, 1], args.port)))?;
    link.set_version_policy(ap.version_policy());
    if let Some(r) = args.remote {
        link.set_remote(r)?;
    }
    println!("mavlink_sitl: listening on {} ({:?})", link.local_addr(), args.flavour);
    std::io::stdout().flush().context("stdout")?;

    let start = Instant::now();
    let mut k: u64 = 0;
    let mut next_stats_s = STATS_EVERY_S;
    loop {
        let now = k as f64 * DT_S;
        if args.duration_s.is_some_and(|d| now >= d) {
            break;
        }
        link.exchange(&mut ap, now, &mut vehicle);
        for e in ap.drain_events() {
            log::info!("[{:.2}] {}", e.time_s, e.text);
        }
        if now >= next_stats_s {
            next_stats_s += STATS_EVERY_S;
            log::info!("link {:?}; autopilot {:?}", link.counters(), ap.counters());
        }
        vehicle.step(DT_S);
        k += 1;
        let due = start + Duration::from_secs_f64(k as f64 * DT_S);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    log::info!("link {:?}; autopilot {:?}", link.counters(), ap.counters());
    Ok(())
}
