//! Finding the servo adapter: `port = "auto"` picks a USB serial adapter used for Dynamixel
//! buses — ROBOTIS's U2D2 (an FTDI FT232H), the older USB2Dynamixel and other FTDI bridges —
//! by USB vendor and product id, or by its product name.

/// A serial port as discovery sees it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Candidate {
    /// Device path.
    pub path: String,
    /// USB vendor and product id, for USB ports.
    pub usb: Option<(u16, u16)>,
    /// USB product string, if any.
    pub product: Option<String>,
}

/// USB ids of Dynamixel adapters, best first: (vendor, product, name).
pub const KNOWN_ADAPTERS: [(u16, u16, &str); 4] = [
    (0x0403, 0x6014, "U2D2 (FTDI FT232H)"),
    (0x0403, 0x6001, "USB2Dynamixel / FTDI FT232R"),
    (0x0403, 0x6015, "FTDI FT231X"),
    (0x0403, 0x6010, "FTDI FT2232"),
];

/// Why no port could be chosen.
#[derive(Debug, thiserror::Error)]
pub enum PortError {
    /// Nothing that looks like a Dynamixel adapter is plugged in.
    #[error(
        "no Dynamixel USB adapter found (looked for U2D2 / FTDI by USB id among {0} serial ports); set bus.port in robot.toml or pass --port, or use --sim"
    )]
    NotFound(usize),
    /// Listing serial ports failed.
    #[error("listing serial ports: {0}")]
    List(String),
}

/// The best adapter among `ports`: a known USB id first (in [`KNOWN_ADAPTERS`] order), then a
/// USB port whose product names a U2D2 or Dynamixel.
pub fn choose(ports: &[Candidate]) -> Option<&Candidate> {
    let rank = |c: &Candidate| {
        let by_id = c.usb.and_then(|(v, p)| {
            KNOWN_ADAPTERS
                .iter()
                .position(|&(kv, kp, _)| (kv, kp) == (v, p))
        });
        let by_name = c.product.as_deref().is_some_and(|p| {
            let p = p.to_ascii_lowercase();
            p.contains("u2d2") || p.contains("dynamixel")
        });
        match (by_id, by_name) {
            (Some(i), _) => Some(i),
            (None, true) => Some(KNOWN_ADAPTERS.len()),
            (None, false) => None,
        }
    };
    ports
        .iter()
        .filter_map(|c| rank(c).map(|r| (r, c)))
        .min_by_key(|(r, c)| (*r, c.path.clone()))
        .map(|(_, c)| c)
}

/// The serial ports of this machine.
pub fn list() -> Result<Vec<Candidate>, PortError> {
    let ports = serialport::available_ports().map_err(|e| PortError::List(e.to_string()))?;
    Ok(ports
        .into_iter()
        .map(|p| match p.port_type {
            serialport::SerialPortType::UsbPort(u) => Candidate {
                path: p.port_name,
                usb: Some((u.vid, u.pid)),
                product: u.product,
            },
            _ => Candidate {
                path: p.port_name,
                usb: None,
                product: None,
            },
        })
        .collect())
}

/// Resolves `port` from `robot.toml` or `--port`: a path as it is, `"auto"` by discovery.
pub fn resolve(port: &str) -> Result<String, PortError> {
    if port != "auto" {
        return Ok(port.to_string());
    }
    let ports = list()?;
    choose(&ports)
        .map(|c| c.path.clone())
        .ok_or(PortError::NotFound(ports.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn usb(path: &str, vid: u16, pid: u16, product: Option<&str>) -> Candidate {
        Candidate {
            path: path.into(),
            usb: Some((vid, pid)),
            product: product.map(str::to_string),
        }
    }

    #[test]
    fn a_u2d2_wins_over_other_adapters_and_plain_ports() {
        let ports = vec![
            Candidate {
                path: "/dev/ttyS0".into(),
                usb: None,
                product: None,
            },
            usb("/dev/ttyACM0", 0x2341, 0x0043, Some("Arduino Uno")),
            usb("/dev/ttyUSB1", 0x0403, 0x6001, None),
            usb(
                "/dev/ttyUSB0",
                0x0403,
                0x6014,
                Some("USB <-> Serial Converter"),
            ),
        ];
        assert_eq!(
            choose(&ports).map(|c| c.path.as_str()),
            Some("/dev/ttyUSB0")
        );
        assert_eq!(
            choose(&ports[..3]).map(|c| c.path.as_str()),
            Some("/dev/ttyUSB1")
        );
        assert_eq!(
            choose(&ports[..2]),
            None,
            "an Arduino is not a servo adapter"
        );
    }

    #[test]
    fn an_unknown_id_is_found_by_its_product_name() {
        let ports = vec![usb("/dev/ttyUSB3", 0x1234, 0x5678, Some("ROBOTIS U2D2"))];
        assert_eq!(
            choose(&ports).map(|c| c.path.as_str()),
            Some("/dev/ttyUSB3")
        );
    }

    #[test]
    fn a_configured_path_is_used_as_it_is() {
        assert_eq!(resolve("/dev/pts/7").expect("path"), "/dev/pts/7");
    }
}
