/* Another vendor's DDS on heli's topics: Cyclone DDS with every QoS left at its default (volatile,
 * infinite liveliness lease, no deadline), on C types idlc generated from idl/heli.idl.
 *
 *   cyclone_peer setpoint DOMAIN THETA PSI FROM READERS [ros2]
 *                                                       writes one set-point (in force from FROM s) once
 *                                                       READERS readers matched (volatile: a reader
 *                                                       matched later never gets it); exit 0, 1 if
 *                                                       fewer in 30 s
 *   cyclone_peer truth DOMAIN COUNT [ros2]              reads COUNT heli/plant_truth samples, prints
 *                                                       the last; exit 0, 1 if fewer in 30 s
 * ros2: the names dds.ros2_names gives them (rt/heli/..., heli::msg::dds_::Type_).
 */
#include <dds/dds.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "heli.h"

/* The descriptor under the ROS 2 type name: a copy with m_typename replaced. */
static const dds_topic_descriptor_t* named(const dds_topic_descriptor_t* d, const char* ros2_type, int ros2) {
  if (!ros2) return d;
  dds_topic_descriptor_t* copy = malloc(sizeof *copy);
  memcpy(copy, d, sizeof *copy);
  *(const char**)&copy->m_typename = ros2_type;
  return copy;
}

static dds_entity_t topic(dds_entity_t participant, const dds_topic_descriptor_t* d, const char* name, int ros2) {
  char wire[128];
  snprintf(wire, sizeof wire, "%s%s", ros2 ? "rt/" : "", name);
  const dds_entity_t t = dds_create_topic(participant, d, wire, NULL, NULL);
  if (t < 0) {
    fprintf(stderr, "cyclone_peer: cannot create topic %s: %s\n", wire, dds_strretcode(-t));
    exit(2);
  }
  return t;
}

static int send_setpoint(dds_entity_t participant, double theta, double psi, double from, int readers, int ros2) {
  const dds_entity_t t = topic(participant, named(&heli_msg_SetPoint_desc, "heli::msg::dds_::SetPoint_", ros2), "heli/setpoint", ros2);
  const dds_entity_t writer = dds_create_writer(participant, t, NULL, NULL);
  dds_publication_matched_status_t matched = {0};
  for (int i = 0; i < 300 && (int)matched.current_count < readers; ++i) {
    dds_sleepfor(DDS_MSECS(100));
    dds_get_publication_matched_status(writer, &matched);
  }
  if ((int)matched.current_count < readers) {
    fprintf(stderr, "cyclone_peer: %d of %d readers of heli/setpoint matched in 30 s\n", (int)matched.current_count, readers);
    return 1;
  }
  const heli_msg_SetPoint s = {.stamp = from, .theta = theta, .psi = psi, .index = 0, .count = 1};
  dds_write(writer, &s);
  dds_sleepfor(DDS_SECS(2)); /* a reliable writer: let the reader acknowledge before we leave */
  printf("sent set-point theta %g psi %g from t = %g s to %d reader(s)\n", theta, psi, from, (int)matched.current_count);
  return 0;
}

static int read_truth(dds_entity_t participant, int count, int ros2) {
  const dds_entity_t t =
      topic(participant, named(&heli_msg_PlantTruth_desc, "heli::msg::dds_::PlantTruth_", ros2), "heli/plant_truth", ros2);
  const dds_entity_t reader = dds_create_reader(participant, t, NULL, NULL);
  int n = 0;
  heli_msg_PlantTruth last = {0};
  for (int i = 0; i < 3000 && n < count; ++i) {
    void* samples[1] = {NULL};
    dds_sample_info_t info[1];
    const int got = dds_take(reader, samples, info, 1, 1);
    if (got <= 0) {
      dds_sleepfor(DDS_MSECS(10));
      continue;
    }
    if (info[0].valid_data) {
      last = *(const heli_msg_PlantTruth*)samples[0];
      ++n;
    }
    dds_return_loan(reader, samples, got);
  }
  if (n < count) {
    fprintf(stderr, "cyclone_peer: %d of %d heli/plant_truth samples in 30 s\n", n, count);
    return 1;
  }
  printf("plant_truth k=%u stamp=%g theta=%g psi=%g vm_pitch=%g\n", (unsigned)last.k, last.stamp, last.theta, last.psi,
         last.vm_pitch);
  return 0;
}

int main(int argc, char** argv) {
  if (argc < 4) {
    fprintf(stderr, "usage: cyclone_peer setpoint DOMAIN THETA PSI FROM READERS [ros2] | truth DOMAIN COUNT [ros2]\n");
    return 2;
  }
  const int setpoint = strcmp(argv[1], "setpoint") == 0;
  const int ros2 = strcmp(argv[argc - 1], "ros2") == 0;
  const dds_entity_t participant = dds_create_participant((dds_domainid_t)atoi(argv[2]), NULL, NULL);
  if (participant < 0) {
    fprintf(stderr, "cyclone_peer: cannot create a participant: %s\n", dds_strretcode(-participant));
    return 2;
  }
  const int status = setpoint && argc >= 7 ? send_setpoint(participant, atof(argv[3]), atof(argv[4]), atof(argv[5]), atoi(argv[6]), ros2)
                                           : read_truth(participant, atoi(argv[3]), ros2);
  dds_delete(participant);
  return status;
}
