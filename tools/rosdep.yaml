# rosdep keys of the Python libraries kdf imports that rosdistro's rosdep database does not
# define (the others, python3-numpy and so on, are rosdistro's own). Each installs the pip
# package that requirements.txt pins. To let rosdep resolve them, add this file to its sources:
#   echo "yaml file://$PWD/tools/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-kdf.list
#   rosdep update
# test/test_package_xml.py checks that every key of this file that a package.xml uses is here.
python3-asammdf-pip:
  debian:
    pip:
      packages: [asammdf]
  ubuntu:
    pip:
      packages: [asammdf]
python3-distributed-pip:
  debian:
    pip:
      packages: [distributed]
  ubuntu:
    pip:
      packages: [distributed]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-nptdms-pip:
  debian:
    pip:
      packages: [npTDMS]
  ubuntu:
    pip:
      packages: [npTDMS]
python3-opentorsion-pip:
  debian:
    pip:
      packages: [opentorsion]
  ubuntu:
    pip:
      packages: [opentorsion]
python3-pymoo-pip:
  debian:
    pip:
      packages: [pymoo]
  ubuntu:
    pip:
      packages: [pymoo]
