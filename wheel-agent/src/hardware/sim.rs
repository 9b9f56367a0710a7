//! `--hardware sim`: the simulator's hardware interface over Zenoh, keyed
//! by module id (`newheel/hw/<wheel>/{command,sensors}`). The newest sensor
//! reading wins; commands go out with real-time priority, express, and are
//! dropped rather than queued under congestion.

use std::sync::{Arc, Mutex};

use newheel_net::{NetError, decode_sample, encode_payload};
use newheel_schemas::{ActuatorCommand, SensorReading, WheelId, WireFormat, keys};
use zenoh::Session;
use zenoh::Wait;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};

use super::Hardware;

/// The simulator's side of one module.
pub struct SimHardware {
    latest: Arc<Mutex<Option<SensorReading>>>,
    publisher: Publisher<'static>,
    _sensors: Subscriber<()>,
}

impl std::fmt::Debug for SimHardware {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimHardware").finish_non_exhaustive()
    }
}

impl SimHardware {
    /// Declares the sensor subscriber and command publisher of `wheel`.
    pub async fn declare(session: &Session, wheel: &WheelId) -> Result<Self, NetError> {
        let latest: Arc<Mutex<Option<SensorReading>>> = Arc::new(Mutex::new(None));
        let sink = latest.clone();
        let sensors = session
            .declare_subscriber(keys::hw_sensors(wheel))
            .callback(
                move |sample| match decode_sample::<SensorReading>(&sample) {
                    Ok(r) => {
                        if let Ok(mut slot) = sink.lock() {
                            // Newest wins; a reordered older reading is dropped.
                            if slot.is_none_or(|cur| r.seq > cur.seq || r.stamp > cur.stamp) {
                                *slot = Some(r);
                            }
                        }
                    }
                    Err(e) => tracing::warn!("bad sensor sample on {}: {e:#}", sample.key_expr()),
                },
            )
            .await
            .map_err(|e| NetError::zenoh("declaring the sensor subscriber", e))?;
        let publisher = session
            .declare_publisher(keys::hw_command(wheel))
            .priority(Priority::RealTime)
            .express(true)
            .congestion_control(CongestionControl::Drop)
            .await
            .map_err(|e| NetError::zenoh("declaring the command publisher", e))?;
        Ok(SimHardware {
            latest,
            publisher,
            _sensors: sensors,
        })
    }
}

impl Hardware for SimHardware {
    fn read(&mut self, now: f64) -> SensorReading {
        let r = self.latest.lock().ok().and_then(|g| *g);
        r.unwrap_or(SensorReading {
            stamp: now,
            ..SensorReading::default()
        })
    }

    fn write(&mut self, cmd: &ActuatorCommand, _now: f64) {
        match encode_payload(cmd, WireFormat::Postcard) {
            Ok((payload, encoding)) => {
                if let Err(e) = self.publisher.put(payload).encoding(encoding).wait() {
                    tracing::warn!("actuator command not sent: {e}");
                }
            }
            Err(e) => tracing::warn!("actuator command not encoded: {e:#}"),
        }
    }
}
