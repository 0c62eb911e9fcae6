//! What both ends of the link counted, for `summary.json`.

use super::faults::LinkFaults;
use hil_protocol::LinkStats;
use serde::Serialize;

/// What the host counted on its end of the link.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct HostLinkStats {
    /// Frames the host sent (duplicates included).
    pub frames_sent: u32,
    /// Host frames the injector corrupted (a byte dropped or a bit flipped).
    pub frames_corrupted_out: u32,
    /// Host frames the injector duplicated.
    pub frames_duplicated: u32,
    /// Answer frames the firmware sent.
    pub answers: u32,
    /// Answer frames the injector corrupted on the way back.
    pub answers_corrupted_in: u32,
    /// Answers the host could not decode (CRC, COBS or postcard errors).
    pub answers_rejected: u32,
    /// Steps whose input never reached the firmware intact, in any try.
    pub steps_lost: u32,
    /// Steps whose output never reached the host intact, in any try.
    pub outputs_lost: u32,
    /// Steps sent again after a missing or damaged answer.
    pub step_retries: u32,
    /// Setup messages sent again after a lost or refused answer.
    pub setup_retries: u32,
    /// Times the firmware was found reset mid-run and set up again.
    pub reboots_detected: u32,
    /// Frames the injector truncated (either way).
    pub frames_truncated: u32,
    /// Step frames the injector sent after the next one.
    pub frames_reordered: u32,
    /// Reboots the injector caused.
    pub resets_injected: u32,
    /// Frames lost to the injected silence.
    pub frames_silenced: u32,
}

/// Both ends' counts, for `summary.json`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LinkReport {
    /// The injected faults.
    pub faults: LinkFaults,
    /// The host's counts.
    pub host: HostLinkStats,
    /// The firmware's counts (`None` if they could not be fetched).
    pub firmware: Option<FirmwareLinkStats>,
}

/// The firmware's [`LinkStats`], serialisable.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct FirmwareLinkStats {
    /// Frames decoded intact.
    pub frames_ok: u32,
    /// Frames that failed their CRC.
    pub crc_errors: u32,
    /// Frames that did not decode.
    pub decode_errors: u32,
    /// Frames longer than the receive buffer.
    pub overflows: u32,
    /// Steps missing from the `seq` sequence (lost), plus stale ones.
    pub out_of_order: u32,
    /// The firmware stack's high-water mark since boot, bytes (`None`
    /// where the target does not measure it: the in-process node).
    pub stack_peak_bytes: Option<u32>,
}

impl From<LinkStats> for FirmwareLinkStats {
    fn from(s: LinkStats) -> Self {
        FirmwareLinkStats {
            frames_ok: s.frames_ok,
            crc_errors: s.crc_errors,
            decode_errors: s.decode_errors,
            overflows: s.overflows,
            out_of_order: s.out_of_order,
            stack_peak_bytes: (s.stack_peak_bytes > 0).then_some(s.stack_peak_bytes),
        }
    }
}
