# What `cmake --install` puts where (GNUInstallDirs; docs/deploy.md). The Debian package build
# (debian/rules) installs everything into debian/tmp and debian/*.install splits it into packages:
#   cranepick              graspd, graspctl, crane-sequencer, crane-view, plc-cli; /etc/cranepick; units, user, folders
#   cranepick-model        the shipped model under /usr/share/cranepick/model/default
#   cranepick-sim          crane-sim, plc-emulator and the benches that need no source tree
#   python3-cranepick-model  the training package (cranepick_model)

set(CRANEPICK_SYSTEMD_UNIT_DIR /lib/systemd/system CACHE PATH "systemd system unit folder (Debian 12)")
# Destinations relative to the prefix where they may be (so `cmake --install --prefix` moves them);
# the package build's prefix /usr makes SYSCONFDIR /etc (GNUInstallDirs).
set(CRANEPICK_SYSUSERS_DIR lib/sysusers.d CACHE PATH "sysusers.d folder")
set(CRANEPICK_TMPFILES_DIR lib/tmpfiles.d CACHE PATH "tmpfiles.d folder")
set(CRANEPICK_PYTHON_DIR lib/python3/dist-packages CACHE PATH "where the training package goes (Debian's python3 path)")
set(CRANEPICK_DATA_DIR ${CMAKE_INSTALL_DATADIR}/cranepick)
set(CRANEPICK_ETC_DIR ${CMAKE_INSTALL_FULL_SYSCONFDIR}/cranepick)  # /etc for the prefix /usr
set(CRANEPICK_DOC_DIR ${CMAKE_INSTALL_DATADIR}/doc/cranepick)

# Programs, each with the one-line description its man page names it by.
set(CRANEPICK_DAEMON_PROGRAMS graspd graspctl crane-sequencer crane-view plc-cli)
set(CRANEPICK_SIM_PROGRAMS crane-sim plc-emulator crane-plan crane-draw plc-bench depth-bench ik-bench)
set(CRANEPICK_WHATIS_graspd "grasp detection daemon of the cranepick log-loading crane")
set(CRANEPICK_WHATIS_graspctl "ask graspd for grasps")
set(CRANEPICK_WHATIS_crane-sequencer "motion sequencer of the cranepick crane")
set(CRANEPICK_WHATIS_plc-cli "move the crane through its PLC link")
set(CRANEPICK_WHATIS_crane-view "the operator's read-only live page of the cranepick crane")
set(CRANEPICK_WHATIS_crane-sim "simulated log piles, camera and crane for cranepick")
set(CRANEPICK_WHATIS_plc-emulator "emulated crane PLC and hydraulics over Modbus/TCP")
set(CRANEPICK_WHATIS_crane-plan "plan the crane's waypoints to a grasp")
set(CRANEPICK_WHATIS_crane-draw "draw the crane model and its workspace as SVG")
set(CRANEPICK_WHATIS_plc-bench "time the PLC link's cycle against a libmodbus client")
set(CRANEPICK_WHATIS_depth-bench "simulated stereo depth against exact depth")
set(CRANEPICK_WHATIS_ik-bench "cranepick's inverse kinematics against KDL")

install(TARGETS ${CRANEPICK_DAEMON_PROGRAMS} ${CRANEPICK_SIM_PROGRAMS} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS ${PROJECT_SOURCE_DIR}/deploy/security/cranepick-pki DESTINATION ${CMAKE_INSTALL_BINDIR})

# Man pages from each program's --help (help2man), where help2man is installed.
find_program(CRANEPICK_HELP2MAN help2man)
if(CRANEPICK_HELP2MAN)
  set(pages)
  foreach(program ${CRANEPICK_DAEMON_PROGRAMS} ${CRANEPICK_SIM_PROGRAMS})
    set(page ${CMAKE_BINARY_DIR}/man/${program}.1)
    add_custom_command(OUTPUT ${page}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/man
      COMMAND ${CRANEPICK_HELP2MAN} --no-info --no-discard-stderr --version-string=${PROJECT_VERSION}
              --name=${CRANEPICK_WHATIS_${program}} --section=1 --output=${page} $<TARGET_FILE:${program}>
      DEPENDS ${program} VERBATIM)
    list(APPEND pages ${page})
  endforeach()
  set(page ${CMAKE_BINARY_DIR}/man/cranepick-pki.1)
  add_custom_command(OUTPUT ${page}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/man
    COMMAND ${CRANEPICK_HELP2MAN} --no-info --version-string=${PROJECT_VERSION}
            "--name=a site's DDS Security PKI (identities, permissions, revocation)" --section=1
            --output=${page} ${PROJECT_SOURCE_DIR}/deploy/security/cranepick-pki
    DEPENDS ${PROJECT_SOURCE_DIR}/deploy/security/cranepick-pki VERBATIM)
  list(APPEND pages ${page})
  add_custom_target(cranepick_man ALL DEPENDS ${pages})
  install(FILES ${pages} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
endif()

# Configuration (conffiles in the package). The installed graspd.yaml points at the installed model
# and the installed sequencer.yaml at a PLC on the crane LAN; everything else is the source tree's.
set(installed ${CMAKE_BINARY_DIR}/installed-config)
file(READ ${PROJECT_SOURCE_DIR}/deploy/config/graspd.yaml text)
string(REPLACE "dir: ../../model/weights/default" "dir: ${CMAKE_INSTALL_FULL_DATADIR}/cranepick/model/default"
       text "${text}")
# secure by default on the crane LAN (docs/security.md): the site's PKI under /etc/cranepick/pki
string(REPLACE "  security: \"\"               # --dds-security overrides; the installed config names /etc/cranepick/pki/participants/graspd"
       "  security: ${CRANEPICK_ETC_DIR}/pki/participants/graspd  # cranepick-pki enrol (docs/security.md)" text "${text}")
file(WRITE ${installed}/graspd.yaml "${text}")
file(READ ${PROJECT_SOURCE_DIR}/deploy/config/sequencer.yaml text)
string(REPLACE "  host: 127.0.0.1\n  port: 5020\n"
       "  host: 192.168.10.20      # the crane's PLC on the crane LAN (docs/deploy.md)\n  port: 502\n" text "${text}")
string(REPLACE "  realtime_priority: 0 " "  realtime_priority: 40" text "${text}")
string(REPLACE "  lock_memory: false " "  lock_memory: true  " text "${text}")
string(REPLACE "  security: \"\"              # --dds-security overrides; installed: /etc/cranepick/pki/participants/sequencer"
       "  security: ${CRANEPICK_ETC_DIR}/pki/participants/sequencer  # cranepick-pki enrol (docs/security.md)" text "${text}")
file(WRITE ${installed}/sequencer.yaml "${text}")
file(READ ${PROJECT_SOURCE_DIR}/deploy/config/view.yaml text)
string(REPLACE "  security: \"\"              # a cranepick-pki participant folder (role monitor); \"\" for none"
       "  security: ${CRANEPICK_ETC_DIR}/pki/participants/view  # cranepick-pki enrol SITE view monitor (docs/security.md)" text "${text}")
file(WRITE ${installed}/view.yaml "${text}")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${PROJECT_SOURCE_DIR}/deploy/config/graspd.yaml ${PROJECT_SOURCE_DIR}/deploy/config/sequencer.yaml
             ${PROJECT_SOURCE_DIR}/deploy/config/view.yaml)
install(FILES ${installed}/graspd.yaml ${installed}/sequencer.yaml ${installed}/view.yaml
              ${PROJECT_SOURCE_DIR}/deploy/config/crane.yaml ${PROJECT_SOURCE_DIR}/deploy/config/camera.yaml
        DESTINATION ${CRANEPICK_ETC_DIR})
install(FILES ${PROJECT_SOURCE_DIR}/deploy/cyclonedds/crane-lan.xml DESTINATION ${CRANEPICK_ETC_DIR}
        RENAME cyclonedds.xml)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/cyclonedds/loopback.xml ${PROJECT_SOURCE_DIR}/deploy/cyclonedds/crane-lan.xml
        DESTINATION ${CRANEPICK_DATA_DIR}/cyclonedds)

# The model the daemons load (model.pt stays with the training package's users: the source tree).
install(FILES ${PROJECT_SOURCE_DIR}/model/weights/default/manifest.json
              ${PROJECT_SOURCE_DIR}/model/weights/default/MODEL_CARD.md
        DESTINATION ${CRANEPICK_DATA_DIR}/model/default)
file(GLOB graphs ${PROJECT_SOURCE_DIR}/model/weights/default/*.onnx)
install(FILES ${graphs} DESTINATION ${CRANEPICK_DATA_DIR}/model/default)

# systemd: units, the user, the state folders.
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/graspd.service
              ${PROJECT_SOURCE_DIR}/deploy/systemd/crane-sequencer.service
              ${PROJECT_SOURCE_DIR}/deploy/systemd/crane-view.service
        DESTINATION ${CRANEPICK_SYSTEMD_UNIT_DIR})
install(FILES ${PROJECT_SOURCE_DIR}/deploy/sysusers/cranepick.conf DESTINATION ${CRANEPICK_SYSUSERS_DIR})
install(FILES ${PROJECT_SOURCE_DIR}/deploy/tmpfiles/cranepick.conf DESTINATION ${CRANEPICK_TMPFILES_DIR})

# Documentation the units and the man pages point at.
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_SOURCE_DIR}/docs/deploy.md ${PROJECT_SOURCE_DIR}/docs/service.md ${PROJECT_SOURCE_DIR}/docs/view.md
              ${PROJECT_SOURCE_DIR}/docs/sequencer.md ${PROJECT_SOURCE_DIR}/docs/plc.md ${PROJECT_SOURCE_DIR}/docs/crane.md
              ${PROJECT_SOURCE_DIR}/docs/detection.md ${PROJECT_SOURCE_DIR}/docs/sim.md ${PROJECT_SOURCE_DIR}/plc/REGISTERS.md
        DESTINATION ${CRANEPICK_DOC_DIR})

# The training package, as Debian's python3 finds it (its tests stay in the source tree).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/model/cranepick_model DESTINATION ${CRANEPICK_PYTHON_DIR}
        PATTERN __pycache__ EXCLUDE PATTERN "*.pyc" EXCLUDE)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/model/configs DESTINATION ${CRANEPICK_DATA_DIR}/training)
