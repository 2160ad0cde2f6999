# The Bullet rig: needs Bullet's double-precision build (PkgConfig::BULLET from bullet-float64
# carries -DBT_USE_DOUBLE_PRECISION; see TOOLCHAIN.md).
add_library(heli_bullet_rig src/bullet_rig.cpp)
target_include_directories(heli_bullet_rig PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(heli_bullet_rig PUBLIC heli_model PkgConfig::BULLET)

# The plant participant.
add_library(heli_plant_node src/plant_node.cpp)
target_link_libraries(heli_plant_node PUBLIC heli_config PRIVATE heli_bullet_rig heli_node)
