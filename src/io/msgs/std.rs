//! Standard ROS 2 (Jazzy) message types used by the node, with their `.msg` definitions.
//!
//! Field definitions follow the upstream interface packages (`builtin_interfaces`,
//! `std_msgs`, `geometry_msgs`, `nav_msgs`, `diagnostic_msgs`); comments are left out.

use serde::{Deserialize, Serialize};

use super::{RosMsg, fixed_array};

/// `builtin_interfaces/msg/Time` definition.
pub(crate) const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";
/// `std_msgs/msg/Header` definition.
pub(crate) const HEADER_MSG: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
/// `geometry_msgs/msg/Vector3` definition.
pub(crate) const VECTOR3_MSG: &str = "float64 x\nfloat64 y\nfloat64 z\n";
/// `geometry_msgs/msg/Point` definition.
pub(crate) const POINT_MSG: &str = "float64 x\nfloat64 y\nfloat64 z\n";
/// `geometry_msgs/msg/Quaternion` definition.
pub(crate) const QUATERNION_MSG: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
/// `geometry_msgs/msg/Pose` definition.
pub(crate) const POSE_MSG: &str = "Point position\nQuaternion orientation\n";
/// `geometry_msgs/msg/PoseWithCovariance` definition.
pub(crate) const POSE_WITH_COVARIANCE_MSG: &str = "Pose pose\nfloat64[36] covariance\n";
/// `geometry_msgs/msg/Twist` definition.
pub(crate) const TWIST_MSG: &str = "Vector3 linear\nVector3 angular\n";
/// `geometry_msgs/msg/TwistStamped` definition.
pub(crate) const TWIST_STAMPED_MSG: &str = "std_msgs/Header header\nTwist twist\n";
/// `geometry_msgs/msg/TwistWithCovariance` definition.
pub(crate) const TWIST_WITH_COVARIANCE_MSG: &str = "Twist twist\nfloat64[36] covariance\n";
/// `geometry_msgs/msg/TwistWithCovarianceStamped` definition.
pub(crate) const TWIST_WITH_COVARIANCE_STAMPED_MSG: &str =
    "std_msgs/Header header\nTwistWithCovariance twist\n";
/// `geometry_msgs/msg/Vector3Stamped` definition.
pub(crate) const VECTOR3_STAMPED_MSG: &str = "std_msgs/Header header\nVector3 vector\n";
/// `nav_msgs/msg/Odometry` definition.
pub(crate) const ODOMETRY_MSG: &str = "std_msgs/Header header\nstring child_frame_id\n\
geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n";
/// `sensor_msgs/msg/Imu` definition.
pub(crate) const IMU_MSG: &str = "std_msgs/Header header\n\
geometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n\
geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n\
geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n";
/// `sensor_msgs/msg/NavSatStatus` definition.
pub(crate) const NAV_SAT_STATUS_MSG: &str = "int8 STATUS_UNKNOWN = -2\nint8 STATUS_NO_FIX = -1\n\
int8 STATUS_FIX = 0\nint8 STATUS_SBAS_FIX = 1\nint8 STATUS_GBAS_FIX = 2\n\nint8 status\n\n\
uint16 SERVICE_UNKNOWN = 0\nuint16 SERVICE_GPS = 1\nuint16 SERVICE_GLONASS = 2\n\
uint16 SERVICE_COMPASS = 4\nuint16 SERVICE_GALILEO = 8\n\nuint16 service\n";
/// `sensor_msgs/msg/NavSatFix` definition.
pub(crate) const NAV_SAT_FIX_MSG: &str = "std_msgs/Header header\nNavSatStatus status\n\
float64 latitude\nfloat64 longitude\nfloat64 altitude\nfloat64[9] position_covariance\n\n\
uint8 COVARIANCE_TYPE_UNKNOWN = 0\nuint8 COVARIANCE_TYPE_APPROXIMATED = 1\n\
uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN = 2\nuint8 COVARIANCE_TYPE_KNOWN = 3\n\n\
uint8 position_covariance_type\n";
/// `diagnostic_msgs/msg/DiagnosticArray` definition.
pub(crate) const DIAGNOSTIC_ARRAY_MSG: &str = "std_msgs/Header header\nDiagnosticStatus[] status\n";
/// `diagnostic_msgs/msg/DiagnosticStatus` definition.
pub(crate) const DIAGNOSTIC_STATUS_MSG: &str = "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\n\n\
byte level\nstring name\nstring message\nstring hardware_id\nKeyValue[] values\n";
/// `diagnostic_msgs/msg/KeyValue` definition.
pub(crate) const KEY_VALUE_MSG: &str = "string key\nstring value\n";

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, `0..1_000_000_000`.
    pub nanosec: u32,
}
ros_msg!(Time, "builtin_interfaces/msg/Time", TIME_MSG);

impl Time {
    /// Time from nanoseconds since the epoch (floor division, so negative times work).
    #[must_use]
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000);
        Self {
            sec: i32::try_from(sec).unwrap_or(if sec < 0 { i32::MIN } else { i32::MAX }),
            nanosec: u32::try_from(nanosec).unwrap_or(0),
        }
    }

    /// Nanoseconds since the epoch.
    #[must_use]
    pub fn as_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    /// Time stamp of the data.
    pub stamp: Time,
    /// Coordinate frame of the data.
    pub frame_id: String,
}
ros_msg!(Header, "std_msgs/msg/Header", HEADER_MSG);

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
}
ros_msg!(Vector3, "geometry_msgs/msg/Vector3", VECTOR3_MSG);

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// x coordinate.
    pub x: f64,
    /// y coordinate.
    pub y: f64,
    /// z coordinate.
    pub z: f64,
}
ros_msg!(Point, "geometry_msgs/msg/Point", POINT_MSG);

/// `geometry_msgs/msg/Quaternion` (default is the identity rotation, as in ROS).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
    /// w (scalar) component.
    pub w: f64,
}
ros_msg!(Quaternion, "geometry_msgs/msg/Quaternion", QUATERNION_MSG);

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}
ros_msg!(Pose, "geometry_msgs/msg/Pose", POSE_MSG);

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// Pose.
    pub pose: Pose,
    /// 6x6 row-major covariance of (x, y, z, rot x, rot y, rot z).
    #[serde(with = "fixed_array")]
    pub covariance: [f64; 36],
}
ros_msg!(
    PoseWithCovariance,
    "geometry_msgs/msg/PoseWithCovariance",
    POSE_WITH_COVARIANCE_MSG
);

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}

/// `geometry_msgs/msg/Twist`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity (m/s).
    pub linear: Vector3,
    /// Angular velocity (rad/s).
    pub angular: Vector3,
}
ros_msg!(Twist, "geometry_msgs/msg/Twist", TWIST_MSG);

/// `geometry_msgs/msg/TwistStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistStamped {
    /// Header.
    pub header: Header,
    /// Twist.
    pub twist: Twist,
}
ros_msg!(
    TwistStamped,
    "geometry_msgs/msg/TwistStamped",
    TWIST_STAMPED_MSG
);

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// Twist.
    pub twist: Twist,
    /// 6x6 row-major covariance of (vx, vy, vz, wx, wy, wz).
    #[serde(with = "fixed_array")]
    pub covariance: [f64; 36],
}
ros_msg!(
    TwistWithCovariance,
    "geometry_msgs/msg/TwistWithCovariance",
    TWIST_WITH_COVARIANCE_MSG
);

impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self {
            twist: Twist::default(),
            covariance: [0.0; 36],
        }
    }
}

/// `geometry_msgs/msg/TwistWithCovarianceStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistWithCovarianceStamped {
    /// Header.
    pub header: Header,
    /// Twist with covariance.
    pub twist: TwistWithCovariance,
}
ros_msg!(
    TwistWithCovarianceStamped,
    "geometry_msgs/msg/TwistWithCovarianceStamped",
    TWIST_WITH_COVARIANCE_STAMPED_MSG
);

/// `geometry_msgs/msg/Vector3Stamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3Stamped {
    /// Header.
    pub header: Header,
    /// Vector.
    pub vector: Vector3,
}
ros_msg!(
    Vector3Stamped,
    "geometry_msgs/msg/Vector3Stamped",
    VECTOR3_STAMPED_MSG
);

/// `nav_msgs/msg/Odometry`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Odometry {
    /// Header; `frame_id` is the frame of the pose.
    pub header: Header,
    /// Frame of the twist.
    pub child_frame_id: String,
    /// Pose with covariance.
    pub pose: PoseWithCovariance,
    /// Twist with covariance.
    pub twist: TwistWithCovariance,
}
ros_msg!(Odometry, "nav_msgs/msg/Odometry", ODOMETRY_MSG);

/// `sensor_msgs/msg/Imu`: orientation of the body in the world frame (`v_world = q
/// v_body`), angular rate and specific force in body axes. A covariance whose first
/// element is -1 marks the quantity as not provided (REP 145).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Imu {
    /// Header; `frame_id` is the body (sensor) frame.
    pub header: Header,
    /// Orientation.
    pub orientation: Quaternion,
    /// Its covariance (rad^2, about x, y, z).
    #[serde(with = "fixed_array")]
    pub orientation_covariance: [f64; 9],
    /// Angular rate, rad/s.
    pub angular_velocity: Vector3,
    /// Its covariance.
    #[serde(with = "fixed_array")]
    pub angular_velocity_covariance: [f64; 9],
    /// Specific force ("linear acceleration" including the reaction to gravity), m/s^2.
    pub linear_acceleration: Vector3,
    /// Its covariance.
    #[serde(with = "fixed_array")]
    pub linear_acceleration_covariance: [f64; 9],
}
ros_msg!(Imu, "sensor_msgs/msg/Imu", IMU_MSG);

/// `sensor_msgs/msg/NavSatStatus`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct NavSatStatus {
    /// Fix status (`STATUS_*`; a fix is valid when >= 0).
    pub status: i8,
    /// GNSS services used (bits).
    pub service: u16,
}
ros_msg!(
    NavSatStatus,
    "sensor_msgs/msg/NavSatStatus",
    NAV_SAT_STATUS_MSG
);

/// `sensor_msgs/msg/NavSatFix`: a WGS-84 position, latitude and longitude in degrees,
/// ellipsoidal altitude in m.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NavSatFix {
    /// Header.
    pub header: Header,
    /// Fix status.
    pub status: NavSatStatus,
    /// Latitude, deg.
    pub latitude: f64,
    /// Longitude, deg.
    pub longitude: f64,
    /// Altitude above the WGS-84 ellipsoid, m.
    pub altitude: f64,
    /// ENU position covariance, m^2, row-major.
    #[serde(with = "fixed_array")]
    pub position_covariance: [f64; 9],
    /// `COVARIANCE_TYPE_*`.
    pub position_covariance_type: u8,
}
ros_msg!(NavSatFix, "sensor_msgs/msg/NavSatFix", NAV_SAT_FIX_MSG);

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct KeyValue {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}
ros_msg!(KeyValue, "diagnostic_msgs/msg/KeyValue", KEY_VALUE_MSG);

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// Level: [`DiagnosticStatus::OK`], `WARN`, `ERROR` or `STALE`.
    pub level: u8,
    /// Name of the component.
    pub name: String,
    /// Human-readable status.
    pub message: String,
    /// Hardware identifier.
    pub hardware_id: String,
    /// Extra values.
    pub values: Vec<KeyValue>,
}
ros_msg!(
    DiagnosticStatus,
    "diagnostic_msgs/msg/DiagnosticStatus",
    DIAGNOSTIC_STATUS_MSG
);

impl DiagnosticStatus {
    /// Level OK.
    pub const OK: u8 = 0;
    /// Level WARN.
    pub const WARN: u8 = 1;
    /// Level ERROR.
    pub const ERROR: u8 = 2;
    /// Level STALE.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Header.
    pub header: Header,
    /// Statuses.
    pub status: Vec<DiagnosticStatus>,
}
ros_msg!(
    DiagnosticArray,
    "diagnostic_msgs/msg/DiagnosticArray",
    DIAGNOSTIC_ARRAY_MSG
);
