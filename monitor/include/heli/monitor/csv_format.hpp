// One CSV layout per message type: the header is the IDL's field names (arrays as name_0..),
// one row per sample, stamps in seconds, full double precision.
#pragma once

#include <ostream>
#include <string>

#include "heli.h"

namespace heli {

void write_csv_header(std::ostream& out, const msg::Measurement&);
void write_csv_row(std::ostream& out, const msg::Measurement& m);
void write_csv_header(std::ostream& out, const msg::StateEstimate&);
void write_csv_row(std::ostream& out, const msg::StateEstimate& m);
void write_csv_header(std::ostream& out, const msg::ActuatorCommand&);
void write_csv_row(std::ostream& out, const msg::ActuatorCommand& m);
void write_csv_header(std::ostream& out, const msg::ControllerStatus&);
void write_csv_row(std::ostream& out, const msg::ControllerStatus& m);
void write_csv_header(std::ostream& out, const msg::PlantTruth&);
void write_csv_row(std::ostream& out, const msg::PlantTruth& m);
void write_csv_header(std::ostream& out, const msg::BoardTelemetry&);
void write_csv_row(std::ostream& out, const msg::BoardTelemetry& m);
void write_csv_header(std::ostream& out, const msg::LinkStatus&);
void write_csv_row(std::ostream& out, const msg::LinkStatus& m);
void write_csv_header(std::ostream& out, const msg::SetPoint&);
void write_csv_row(std::ostream& out, const msg::SetPoint& m);

// The unit (or meaning, for counters and enums) of a CSV column, by its name.
std::string csv_unit(const std::string& column);
// units.yaml, the sidecar of a recorded folder: per CSV file, each column's unit.
std::string csv_units_yaml();

}  // namespace heli
