//! The two requests the CLI (and the simulator's runner, and any tool)
//! makes of a body agent: [`send_command`] and [`query_status`].
//!
//! # Reaching a robot that is not known yet
//!
//! A new peer learns the queryables of the network shortly after its
//! session opens (Zenoh's `open` waits up to `scouting/delay`, 500 ms, for
//! the initial declarations of the peers it connects to). A query that
//! matches no queryable at all is finalised by Zenoh at once, without a
//! reply: nobody received it. [`send_command`] and [`query_status`] then
//! ask again every [`RETRY_PERIOD`] until their timeout lapses, so a
//! command typed while the robot or the connection is still coming up
//! still arrives. A query that did reach a queryable is never repeated: a
//! command is delivered at most once.

use std::time::Duration;

use tokio::time::Instant;
use zenoh::Session;
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::query::{Reply, ReplyError};

use newheel_schemas::{
    Command, CommandReply, ErrorCode, RobotId, RobotStatus, SimReply, SimRequest, WireFormat, keys,
};

use crate::codec::FORMAT_PARAMETER;
use crate::{NetError, decode_payload, decode_sample, encode_payload};

/// How often a query that reached nobody is asked again.
pub const RETRY_PERIOD: Duration = Duration::from_millis(100);

/// Extra time given to Zenoh, beyond a query's own timeout, to deliver its
/// timeout reply before the CLI stops waiting on its own.
const REPLY_GRACE: Duration = Duration::from_millis(500);

/// How a robot answered a command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Accepted and applied; the robot's detail (may be empty).
    Ack(String),
    /// Refused, nothing changed: the machine-readable code and the
    /// robot's reason.
    Refused(ErrorCode, String),
    /// Nothing answered within the timeout.
    NoAnswer,
}

/// Why a request to a robot failed, other than by the robot's refusal or
/// silence.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// A local failure: the command could not be encoded, or Zenoh refused
    /// to send the query.
    #[error(transparent)]
    Net(#[from] NetError),
    /// Something answered, but not with a message this CLI can decode
    /// (another protocol version, say).
    #[error("the reply on {key} is not a valid {what}")]
    BadReply {
        /// The key queried.
        key: String,
        /// The type expected.
        what: &'static str,
        /// The decoding error.
        #[source]
        source: NetError,
    },
    /// Something answered with a Zenoh error reply.
    #[error("{key} answered with an error: {message}")]
    ReplyError {
        /// The key queried.
        key: String,
        /// The error reply's payload, as text.
        message: String,
    },
}

impl RemoteError {
    /// The robot side is at fault (exit status 1), rather than this
    /// process (exit status 2).
    pub fn is_remote(&self) -> bool {
        !matches!(self, RemoteError::Net(_))
    }
}

/// Sends `command` to `robot` as the payload of a query on
/// `newheel/<robot>/cmd` (postcard, see [`encode_command`]) and decodes the [`CommandReply`] of the first
/// reply. Waits at most `timeout` (see the [module documentation](self)
/// for the retries while nothing is reachable).
///
/// # Errors
///
/// [`RemoteError::Net`] if the command cannot be encoded or the query
/// cannot be sent; [`RemoteError::BadReply`] if the reply does not decode;
/// [`RemoteError::ReplyError`] for a Zenoh error reply.
pub async fn send_command(
    session: &Session,
    robot: &RobotId,
    command: &Command,
    timeout: Duration,
) -> Result<Outcome, RemoteError> {
    let key = keys::cmd(robot);
    let payload = encode_command(command)?;
    let Some(reply) = query_first(session, &key, Some(&payload), timeout).await? else {
        return Ok(Outcome::NoAnswer);
    };
    match reply.result() {
        Ok(sample) => match decode_sample::<CommandReply>(sample) {
            Ok(CommandReply::Ack { detail }) => Ok(Outcome::Ack(detail)),
            Ok(CommandReply::Error { code, reason }) => Ok(Outcome::Refused(code, reason)),
            Err(source) => Err(RemoteError::BadReply {
                key,
                what: "CommandReply",
                source,
            }),
        },
        Err(err) => Err(RemoteError::ReplyError {
            key,
            message: reply_error_text(err),
        }),
    }
}

/// A command's query payload: postcard, unless postcard does not carry this
/// command faithfully, then JSON (which every body agent also decodes).
///
/// postcard is not self-describing: a field that serde skips when it is
/// `None` (`skip_serializing_if`) is missing on the wire and the decoder
/// runs out of bytes. Each payload is therefore decoded back before it is
/// sent, and a command that does not survive the round trip goes as JSON.
///
/// # Errors
///
/// [`NetError`] if neither encoding works.
pub fn encode_command(command: &Command) -> Result<(ZBytes, Encoding), NetError> {
    let (bytes, encoding) = encode_payload(command, WireFormat::Postcard)?;
    if decode_payload::<Command>(&bytes, &encoding).is_ok_and(|back| back == *command) {
        return Ok((bytes, encoding));
    }
    tracing::debug!("{command:?} does not round-trip through postcard; sending it as JSON");
    encode_payload(command, WireFormat::Json)
}

/// Queries `newheel/<robot>/status?format=json` and decodes the
/// [`RobotStatus`] of the first reply, in whatever format its encoding
/// names. `Ok(None)` if nothing answered within `timeout`.
///
/// # Errors
///
/// As [`send_command`].
pub async fn query_status(
    session: &Session,
    robot: &RobotId,
    timeout: Duration,
) -> Result<Option<RobotStatus>, RemoteError> {
    let key = keys::status(robot);
    let selector = format!("{key}?{FORMAT_PARAMETER}=json");
    let Some(reply) = query_first(session, &selector, None, timeout).await? else {
        return Ok(None);
    };
    match reply.result() {
        Ok(sample) => decode_sample::<RobotStatus>(sample)
            .map(Some)
            .map_err(|source| RemoteError::BadReply {
                key,
                what: "RobotStatus",
                source,
            }),
        Err(err) => Err(RemoteError::ReplyError {
            key,
            message: reply_error_text(err),
        }),
    }
}

/// Sends a control request to the simulator (`newheel/sim/ctl`), postcard.
/// `Ok(None)` if no simulator answered within `timeout`.
///
/// # Errors
///
/// As [`send_command`].
pub async fn sim_request(
    session: &Session,
    request: &SimRequest,
    timeout: Duration,
) -> Result<Option<SimReply>, RemoteError> {
    let key = keys::sim_ctl();
    let payload = encode_payload(request, WireFormat::Postcard)?;
    let Some(reply) = query_first(session, &key, Some(&payload), timeout).await? else {
        return Ok(None);
    };
    match reply.result() {
        Ok(sample) => decode_sample::<SimReply>(sample)
            .map(Some)
            .map_err(|source| RemoteError::BadReply {
                key,
                what: "SimReply",
                source,
            }),
        Err(err) => Err(RemoteError::ReplyError {
            key,
            message: reply_error_text(err),
        }),
    }
}

/// The first reply to a `get` on `selector`, asking again while the query
/// reaches nobody; `None` once `timeout` has passed without a reply.
async fn query_first(
    session: &Session,
    selector: &str,
    payload: Option<&(ZBytes, Encoding)>,
    timeout: Duration,
) -> Result<Option<Reply>, NetError> {
    let deadline = Instant::now() + timeout;
    loop {
        let remaining = deadline.saturating_duration_since(Instant::now());
        if remaining.is_zero() {
            return Ok(None);
        }
        let mut get = session.get(selector).timeout(remaining);
        if let Some((bytes, encoding)) = payload {
            get = get.payload(bytes.clone()).encoding(encoding.clone());
        }
        let replies = get
            .await
            .map_err(|e| NetError::zenoh(format!("querying {selector}"), e))?;
        match tokio::time::timeout(remaining + REPLY_GRACE, replies.recv_async()).await {
            Ok(Ok(reply)) if is_timeout_reply(&reply) => return Ok(None),
            Ok(Ok(reply)) => return Ok(Some(reply)),
            Ok(Err(_)) => {
                // Finalised without a reply: no queryable matched (yet).
                tracing::debug!("{selector}: nobody reached yet; asking again");
                let left = deadline.saturating_duration_since(Instant::now());
                tokio::time::sleep(RETRY_PERIOD.min(left)).await;
            }
            Err(_) => return Ok(None),
        }
    }
}

/// Zenoh's own timeout reply: an error with the payload `Timeout`, made
/// either by this session or by the routing of the queryable's side.
fn is_timeout_reply(reply: &Reply) -> bool {
    reply
        .result()
        .is_err_and(|err| reply_error_text(err) == "Timeout")
}

/// An error reply's payload as text (lossy for non-UTF-8 bytes).
fn reply_error_text(err: &ReplyError) -> String {
    let bytes = err.payload().to_bytes();
    String::from_utf8_lossy(&bytes).trim().to_owned()
}

/// The snake_case wire name of an error code (`out_of_range`).
pub fn error_code_name(code: ErrorCode) -> String {
    match serde_json::to_value(code) {
        Ok(serde_json::Value::String(s)) => s,
        _ => format!("{code:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::{STEP, fake_body, pair, reply_value, robot, sample_status};
    use crate::{format_of, reply_format};
    use newheel_schemas::{ModeRequest, WheelId, command::WheelCommand};
    use tokio::time::timeout;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn send_command_gets_acks_and_refusals() {
        let (a, b) = pair().await;
        let serve = fake_body(&a, "t1").await;
        let t1 = robot("t1");
        let wait = Duration::from_secs(5);

        let ack = timeout(STEP, send_command(&b, &t1, &Command::Stop, wait))
            .await
            .unwrap()
            .unwrap();
        assert_eq!(ack, Outcome::Ack("stopped".into()));

        let mode = Command::Mode(newheel_schemas::command::ModeCommand {
            mode: ModeRequest::Diff,
            icr: None,
        });
        let ack = timeout(STEP, send_command(&b, &t1, &mode, wait))
            .await
            .unwrap()
            .unwrap();
        assert_eq!(ack, Outcome::Ack("mode diff".into()));

        let eject = Command::Eject(WheelCommand {
            wheel: WheelId::new("w9").unwrap(),
        });
        let refused = timeout(STEP, send_command(&b, &t1, &eject, wait))
            .await
            .unwrap()
            .unwrap();
        assert_eq!(
            refused,
            Outcome::Refused(ErrorCode::UnknownWheel, "no wheel w9 on this robot".into())
        );
        assert_eq!(error_code_name(ErrorCode::UnknownWheel), "unknown_wheel");

        serve.abort();
        timeout(STEP, b.close()).await.unwrap().unwrap();
        timeout(STEP, a.close()).await.unwrap().unwrap();
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn nobody_or_a_silent_queryable_is_no_answer() {
        let (a, b) = pair().await;
        let short = Duration::from_millis(300);

        // Nobody serves t2: every attempt is finalised at once; retried
        // until the timeout.
        let started = Instant::now();
        let outcome = timeout(STEP, send_command(&b, &robot("t2"), &Command::Stop, short))
            .await
            .unwrap()
            .unwrap();
        assert_eq!(outcome, Outcome::NoAnswer);
        assert!(started.elapsed() >= short, "{:?}", started.elapsed());
        assert_eq!(
            timeout(STEP, query_status(&b, &robot("t2"), short))
                .await
                .unwrap()
                .unwrap(),
            None
        );

        // A queryable that holds the query without answering: Zenoh's
        // timeout reply.
        let silent = timeout(STEP, a.declare_queryable(keys::cmd(&robot("t3"))))
            .await
            .unwrap()
            .unwrap();
        let hold = tokio::spawn(async move {
            let mut held = Vec::new();
            while let Ok(query) = silent.recv_async().await {
                held.push(query);
            }
        });
        let outcome = timeout(STEP, send_command(&b, &robot("t3"), &Command::Stop, short))
            .await
            .unwrap()
            .unwrap();
        assert_eq!(outcome, Outcome::NoAnswer);

        hold.abort();
        timeout(STEP, b.close()).await.unwrap().unwrap();
        timeout(STEP, a.close()).await.unwrap().unwrap();
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn query_status_asks_for_json_and_error_replies_are_remote_errors() {
        let (a, b) = pair().await;
        let status = sample_status("t1");
        let queryable = timeout(STEP, a.declare_queryable(keys::status(&robot("t1"))))
            .await
            .unwrap()
            .unwrap();
        let served = status.clone();
        let serve = tokio::spawn(async move {
            while let Ok(query) = queryable.recv_async().await {
                // Only JSON is served: a postcard request gets an error.
                if reply_format(&query) == WireFormat::Json {
                    reply_value(&query, &served, WireFormat::Json).await;
                } else {
                    timeout(STEP, query.reply_err("JSON only"))
                        .await
                        .unwrap()
                        .unwrap();
                }
            }
        });
        let got = timeout(STEP, query_status(&b, &robot("t1"), Duration::from_secs(5)))
            .await
            .unwrap()
            .unwrap();
        assert_eq!(got, Some(status));

        // A Zenoh error reply to a command.
        let cmd = timeout(STEP, a.declare_queryable(keys::cmd(&robot("t4"))))
            .await
            .unwrap()
            .unwrap();
        let refuse = tokio::spawn(async move {
            while let Ok(query) = cmd.recv_async().await {
                timeout(STEP, query.reply_err("body agent is shutting down"))
                    .await
                    .unwrap()
                    .unwrap();
            }
        });
        let err = timeout(
            STEP,
            send_command(&b, &robot("t4"), &Command::Stop, Duration::from_secs(5)),
        )
        .await
        .unwrap()
        .unwrap_err();
        assert!(err.is_remote(), "{err:?}");
        assert!(
            matches!(&err, RemoteError::ReplyError { message, .. } if message == "body agent is shutting down"),
            "{err:?}"
        );

        serve.abort();
        refuse.abort();
        timeout(STEP, b.close()).await.unwrap().unwrap();
        timeout(STEP, a.close()).await.unwrap().unwrap();
    }

    #[test]
    fn commands_go_as_postcard_when_postcard_carries_them() {
        let stop = encode_command(&Command::Stop).unwrap();
        assert_eq!(format_of(&stop.1), WireFormat::Postcard);
        for icr in [None, Some(newheel_schemas::Vec2 { x: -0.3, y: 0.0 })] {
            let mode = Command::Mode(newheel_schemas::command::ModeCommand {
                mode: ModeRequest::Ackermann,
                icr,
            });
            let (bytes, encoding) = encode_command(&mode).unwrap();
            assert_eq!(decode_payload::<Command>(&bytes, &encoding).unwrap(), mode);
        }
        let with_icr = Command::Mode(newheel_schemas::command::ModeCommand {
            mode: ModeRequest::Omni,
            icr: Some(newheel_schemas::Vec2 { x: 1.0, y: 2.0 }),
        });
        assert_eq!(
            format_of(&encode_command(&with_icr).unwrap().1),
            WireFormat::Postcard
        );
    }

    #[test]
    fn error_codes_have_their_wire_names() {
        assert_eq!(error_code_name(ErrorCode::UnknownWheel), "unknown_wheel");
        let err =
            decode_payload::<Command>(&ZBytes::from(b"{".to_vec()), &Encoding::APPLICATION_JSON)
                .unwrap_err();
        let text = crate::error_chain(&err);
        assert!(
            text.starts_with("cannot encode or decode the payload: json: "),
            "{text}"
        );
        assert_eq!(text.matches("json:").count(), 1, "{text}");
    }
}
