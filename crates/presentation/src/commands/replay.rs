//! `reflex replay FILE.mcap`: the calls a `reflex serve --record` run made, fed to a fresh
//! controller built as that run built its own; every command it gives is compared with the
//! recorded one, bit for bit (the wire body: state, reason, scales, flags, separations,
//! setpoint; and the tick's time).

use std::path::PathBuf;

use reflex_transport::record;
use reflex_transport::wire::{self, Header, Kind};
use reflex_transport::{Clock, Engine, TransportError};

use crate::cli::ReplayArgs;
use crate::commands::serve::{EngineSetup, build_controller};
use crate::error::CliError;

fn body(bytes: &[u8]) -> Result<(f64, &[u8]), TransportError> {
    let (h, b) = wire::read_header(bytes)?;
    if h.kind != Kind::Command {
        return Err(TransportError::Recording(format!(
            "a {} message on the command channel",
            h.kind.as_str()
        )));
    }
    Ok((h.stamp, b))
}

pub fn run(args: &ReplayArgs) -> Result<(), CliError> {
    let rec = record::read(&args.recording)?;
    let setup: EngineSetup = serde_json::from_value(rec.session.clone()).map_err(|e| {
        CliError::Input(format!(
            "{}: the session description is not that of reflex serve: {e}",
            args.recording.display()
        ))
    })?;
    let path = args
        .config
        .clone()
        .unwrap_or_else(|| PathBuf::from(&setup.config));
    let text = std::fs::read_to_string(&path).map_err(|e| {
        CliError::Input(format!(
            "cannot read the configuration {} the recording was made with: {e} (give --config FILE)",
            path.display()
        ))
    })?;
    if text != setup.config_text {
        return Err(CliError::Input(format!(
            "{} is not the configuration the recording was made with (its text differs): restore it or give --config with the original",
            path.display()
        )));
    }
    if !setup.deterministic_planning {
        eprintln!(
            "warning: the recording was made with --planning-wall-clock: a replan cut short by the clock may differ"
        );
    }
    let controller = build_controller(&setup, &path)?;
    let clock = if setup.clock == "ticks" {
        Clock::Ticks
    } else {
        Clock::Joints
    };
    let mut engine = Engine::new(controller, clock);
    let mut replayed: Vec<(f64, Vec<u8>)> = Vec::new();
    let mut out = Vec::new();
    for call in &rec.calls {
        if let Some(tick) = engine.apply(&call.as_call(), &mut |_| {})? {
            let h = Header {
                kind: Kind::Command,
                seq: 0,
                stamp: engine.last_tick().unwrap_or(0.0),
                sent_ns: 0,
            };
            wire::encode_command(&mut out, &h, &tick.command)?;
            replayed.push((h.stamp, out[wire::HEADER_LEN..].to_vec()));
        }
    }
    let mut first_difference = None;
    for (k, recorded) in rec.commands.iter().enumerate() {
        let (stamp, b) = body(recorded)?;
        let same = replayed
            .get(k)
            .is_some_and(|(s, r)| s.to_bits() == stamp.to_bits() && r.as_slice() == b);
        if !same {
            first_difference = Some(k);
            break;
        }
    }
    if first_difference.is_none() && replayed.len() != rec.commands.len() {
        first_difference = Some(replayed.len().min(rec.commands.len()));
    }
    let equal = first_difference.is_none();
    if args.json {
        let doc = serde_json::json!({
            "schema": "reflex.replay",
            "version": 1,
            "calls": rec.calls.len(),
            "recorded_commands": rec.commands.len(),
            "replayed_commands": replayed.len(),
            "equal": equal,
            "first_difference": first_difference,
        });
        println!("{doc}");
    } else {
        println!(
            "reflex replay: {} calls, {} recorded commands, {} replayed: {}",
            rec.calls.len(),
            rec.commands.len(),
            replayed.len(),
            if equal {
                "equal, bit for bit".to_string()
            } else {
                format!("they differ from command {}", first_difference.unwrap_or(0))
            }
        );
    }
    if let Some(k) = first_difference {
        let show = |b: Option<&[u8]>| b.map(|b| format!("{:?}", wire::decode_command(b)));
        let rec_k = rec.commands.get(k).and_then(|c| body(c).ok()).map(|x| x.1);
        return Err(CliError::Replay(format!(
            "command {k} differs: recorded {:?}, replayed {:?}",
            show(rec_k),
            show(replayed.get(k).map(|r| r.1.as_slice()))
        )));
    }
    Ok(())
}
