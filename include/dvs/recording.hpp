// What a real rig records, read back for `dvs detect`: a joint log (time stamps and joint
// angles) and the time stamps of each camera's images, matched by the nearest time stamp.
//
// Joint log, CSV: one row per joint state, "t,q0,q1,...": time in seconds, then the joint
// angles in radians. An optional header row (its first field not a number, e.g. "t,q0,q1"),
// empty lines and lines starting with '#' are skipped.
// Joint log, JSON Lines: one object per line, {"t": seconds, "q": [radians, ...]}; other keys
// are ignored. A file whose name ends in .jsonl, .ndjson or .json, or whose first non-blank
// character is '{', is read as JSON Lines; anything else as CSV.
//
// Image time stamps of one camera folder: `stamps.csv` in the folder ("file,t" per line,
// optional header), else each image's file name without its extension read as seconds
// (e.g. 1712345678.033.png, as ROS image savers name them).
//
// Every reader throws FormatError "FILE:LINE: message" for a bad row: a number that is not
// one, an empty field (a gap in the log), a wrong joint count, or a time stamp not strictly
// after the previous one.
#pragma once

#include <string>
#include <vector>

#include "dvs/formats.hpp"

namespace dvs {

struct JointLog {
  std::string path;
  int dof = 0;
  std::vector<double> t;               ///< strictly increasing (seconds)
  std::vector<Eigen::VectorXd> q;      ///< joint angles (radians), each of size dof
  std::vector<int> line;               ///< line of each entry in the file (1-based)

  std::size_t size() const { return t.size(); }
};

struct JointLogOptions {
  int dof = 0;           ///< expected joint count (0: taken from the first entry)
  double max_gap = 0;    ///< a spacing of more than this between consecutive stamps is an error (s; 0: no check)
};

/// Reads a joint log (CSV or JSON Lines, see above). Throws FormatError naming file and line.
JointLog readJointLog(const std::string& path, const JointLogOptions& options = {});

/// Index of the log entry whose stamp is nearest to t, or -1 when none is within `tolerance`
/// seconds (ties go to the earlier entry).
int nearestEntry(const JointLog& log, double t, double tolerance);

/// One image of a camera folder and its time stamp.
struct StampedImage {
  std::string path;  ///< folder + "/" + file
  double t = 0;      ///< seconds
};

/// The images (.png, .jpg, .jpeg, any case) of `folder` with their time stamps, in time order:
/// from folder/stamps.csv when present (every listed file must exist), else from the file
/// names. Throws FormatError naming the folder, stamps.csv line or file at fault (no image,
/// a name that is not a time, a repeated stamp).
std::vector<StampedImage> readImageStamps(const std::string& folder);

}  // namespace dvs
